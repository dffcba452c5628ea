"""Figures of a run: the analogue of the paper's Fig. 3 (stiffness and assistance, error and
γ, fatigue and stimulation over time) and the hip–knee path with the bands."""

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only; no display needed
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from hapc_drake.config.scenario import LoadedScenario  # noqa: E402
from hapc_drake.config.subject import channel_side  # noqa: E402
from hapc_drake.controller.reference_path import default_path  # noqa: E402
from hapc_drake.ports import (  # noqa: E402
    JOINT_NAMES,
    JOINTS_OF_LEG,
    PHASES,
    joint_phase_entry,
)
from hapc_drake.results.ticks import Ticks  # noqa: E402

LEG = "right"  # the paper shows one leg; the other follows the same pattern


@dataclass(frozen=True)
class RunLabels:
    """What a run's figures take from its scenario besides the ticks: names, the bands
    (degrees) and whether the simulated subject's true muscles differ from the model."""

    name: str
    variant: str
    channels: tuple[str, ...]
    behaviours: tuple[str, ...]  # the human's behaviour names, in order
    r_db_deg: float
    r_fesb0_deg: float
    true_muscles_differ: bool


def run_labels(loaded: LoadedScenario) -> RunLabels:
    """The labels of a run of a loaded (checked) scenario."""
    s = loaded.scenario
    return RunLabels(s.name, s.controller.variant, tuple(s.channels),
                     tuple(b.name for b in s.human.behaviours), s.controller.r_db_deg,
                     s.controller.r_fesb0_deg, bool(s.true_muscle_overrides))


def _per_cycle(t: Ticks, values: np.ndarray, leg: int) -> tuple[np.ndarray, np.ndarray]:
    """Mid-times and RMS of `values` over each completed cycle of `leg`."""
    ends = np.flatnonzero(np.diff(t.cycle[:, leg]) > 0) + 1
    if len(ends) == 0:  # no cycle completed yet (a short run)
        return np.zeros(0), np.zeros((0, *values.shape[1:]))
    starts = np.concatenate([[0], ends[:-1]])
    mid = np.array([t.time[(a + b) // 2] for a, b in zip(starts, ends, strict=True)])
    rms = np.array([np.sqrt(np.mean(values[a:b] ** 2, axis=0))
                    for a, b in zip(starts, ends, strict=True)])
    return mid, rms


def _switches(t: Ticks) -> np.ndarray:
    """Times at which the human's behaviour changes."""
    return t.time[np.flatnonzero(np.diff(t.behaviour) != 0) + 1]


def _mark(ax, switches: np.ndarray) -> None:
    for x in switches:
        ax.axvline(x, color="0.5", linestyle=":", linewidth=1.5)


def _legends(ax, twin) -> None:
    """One legend for an axis and its twin, outside the plot on the right."""
    handles, labels = ax.get_legend_handles_labels()
    more, more_labels = twin.get_legend_handles_labels()
    ax.legend(handles + more, labels + more_labels, loc="upper left", fontsize=7,
              bbox_to_anchor=(1.07, 1.0), borderaxespad=0.0)


def figure_fig3(t: Ticks, labels: RunLabels, path: Path) -> None:
    """Three stacked panels over time for one leg, behaviour switch marked (paper Fig. 3)."""
    leg = 0 if LEG == "right" else 1
    joints = JOINTS_OF_LEG[leg]
    channels = labels.channels
    mine = [m for m, c in enumerate(channels) if channel_side(c) == LEG]
    switches = _switches(t)
    fig, axes = plt.subplots(3, 1, figsize=(13, 10), sharex=True)
    colors = {"hip": "tab:blue", "knee": "tab:orange"}

    ax = axes[0]
    for kind, j in zip(("hip", "knee"), joints, strict=True):
        for phase, style in ((0, "-"), (1, "--")):
            ax.plot(t.time, t.stiffness[:, joint_phase_entry(phase, j)], style, color=colors[kind],
                    label=f"K {kind} {PHASES[phase]}")
    ax.set_ylabel("exo stiffness K (N·m/rad)")
    twin = ax.twinx()
    mid, rms = _per_cycle(t, t.exo_torque[:, joints], leg)
    for kind, col in zip(("hip", "knee"), range(2), strict=True):
        twin.plot(mid, rms[:, col], "o", ms=3, color=colors[kind], alpha=0.6,
                  label=f"RMS torque {kind}")
    twin.set_ylabel("RMS exo torque per cycle (N·m)")
    _legends(ax, twin)
    ax.set_title(f"(a) exoskeleton stiffness and assistance — {LEG} leg")

    ax = axes[1]
    mid, rms = _per_cycle(t, np.rad2deg(t.err[:, joints]), leg)
    for kind, col in zip(("hip", "knee"), range(2), strict=True):
        ax.plot(mid, rms[:, col], "o-", ms=3, color=colors[kind], label=f"RMS error {kind}")
    ax.set_ylabel("RMS path error per cycle (deg)")
    twin = ax.twinx()
    for m in mine:
        for phase, style in ((0, "-"), (1, "--")):
            twin.plot(t.time, t.gamma[:, phase, m], style, linewidth=1,
                      label=f"γ {channels[m]} {PHASES[phase]}")
    twin.set_ylabel("FES ILC gain γ")
    twin.set_ylim(-0.05, 1.05)
    _legends(ax, twin)
    ax.set_title("(b) trajectory error and adaptation of γ")

    ax = axes[2]
    for m in mine:
        ax.plot(t.time, 1.0 - t.fitness[:, m], label=f"fatigue {channels[m]}")
    ax.set_ylabel("estimated fatigue 1 − μ")
    twin = ax.twinx()
    mid, rms = _per_cycle(t, t.pulse_width[:, mine], leg) if mine else (np.zeros(0), None)
    for col, m in enumerate(mine):
        twin.plot(mid, rms[:, col], "o", ms=3, alpha=0.6, label=f"RMS pw {channels[m]}")
    twin.set_ylabel("RMS pulse width per cycle (µs)")
    _legends(ax, twin)
    ax.set_title("(c) muscle fatigue and stimulation")
    ax.set_xlabel("time (s)")
    for ax in axes:
        _mark(ax, switches)
        ax.grid(alpha=0.3)
    fig.suptitle(f"{labels.name} — {labels.variant}"
                 + (" (dotted line: behaviour switch)" if len(switches) else ""))
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def figure_path(t: Ticks, labels: RunLabels, path: Path) -> None:
    """Hip–knee plane: the reference path with the dead band and FES band, and one late cycle
    of each behaviour for each leg."""
    ref = np.rad2deg(default_path().points)
    closed = np.vstack([ref, ref[:1]])
    tangent = 0.5 * (np.roll(ref, -1, axis=0) - np.roll(ref, 1, axis=0))  # periodic, central
    tangent = np.vstack([tangent, tangent[:1]])  # at the points of `closed`
    normal = np.column_stack([-tangent[:, 1], tangent[:, 0]])
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)  # unit normals, degrees apart
    fig, axes = plt.subplots(1, 2, figsize=(11, 5), sharex=True, sharey=True)
    for leg, ax in enumerate(axes):
        joints = JOINTS_OF_LEG[leg]
        ax.plot(closed[:, 0], closed[:, 1], "k-", linewidth=2, label="reference path")
        for radius, color, name in ((labels.r_db_deg, "tab:green", "dead band"),
                                    (labels.r_fesb0_deg, "tab:purple", "FES band (r⁰)")):
            for sign in (1, -1):
                offset = closed + sign * radius * normal
                ax.plot(offset[:, 0], offset[:, 1], color=color, linewidth=0.8,
                        label=f"{name} ±{radius}°" if sign > 0 else None)
        ends = np.flatnonzero(np.diff(t.cycle[:, leg]) > 0) + 1
        for b, behaviour in enumerate(labels.behaviours):
            inside = [i for i in range(len(ends) - 1) if t.behaviour[ends[i]] == b
                      and t.behaviour[ends[i + 1] - 1] == b]
            if inside:
                i = inside[-1]
                q = np.rad2deg(t.q[ends[i]:ends[i + 1]][:, joints])
                ax.plot(q[:, 0], q[:, 1], linewidth=1.2, label=f"{behaviour} (a late cycle)")
        ax.set_title(f"{('right', 'left')[leg]} leg")
        ax.set_xlabel("hip flexion (deg)")
        ax.set_aspect("equal", adjustable="box")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("knee flexion (deg)")
    axes[1].legend(fontsize=8, loc="upper left")
    fig.suptitle("Path control in joint space: reference, bands and the simulated walker")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def figure_joints(t: Ticks, labels: RunLabels, path: Path, seconds: float = 6.0) -> None:
    """Joint angles and reference points over the first and last seconds of the run."""
    fig, axes = plt.subplots(2, 2, figsize=(12, 6), sharey="row")
    windows = (t.time < t.time[0] + seconds, t.time > t.time[-1] - seconds)
    for col, window in enumerate(windows):
        for row, kind in enumerate(("hip", "knee")):
            ax = axes[row, col]
            for leg, name in enumerate(("right", "left")):
                j = JOINTS_OF_LEG[leg][row]
                ax.plot(t.time[window], np.rad2deg(t.q[window, j]), label=f"{name} q")
                ax.plot(t.time[window], np.rad2deg(t.q_ref[window, j]), "--",
                        label=f"{name} q_ref")
            ax.set_ylabel(f"{kind} (deg)")
            ax.grid(alpha=0.3)
    axes[0, 0].set_title("first seconds")
    axes[0, 1].set_title("last seconds")
    axes[1, 0].set_xlabel("time (s)")
    axes[1, 1].set_xlabel("time (s)")
    axes[0, 1].legend(fontsize=8)
    fig.suptitle(f"{labels.name}: joint angles and reference points "
                 f"({', '.join(JOINT_NAMES)})")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


# What comparison.png reads of each row of the comparison table.
COMPARISON_KEYS = ("variant", "error_norm", "exo_norm", "stim_norm", "fatigue_norm", "sum_norm")


def figure_comparison(table: list[dict], path: Path, title: str) -> None:
    """Grouped bars of the normalised metrics per variant (HAPC = 1), as the paper's Fig. 4,
    and the sum of the normalised costs (rows hold COMPARISON_KEYS)."""
    keys = ("error", "exo", "stim", "fatigue")
    labels = ("tracking error", "robotic assistance", "FES", "muscle fatigue")
    fig, (ax, ax_sum) = plt.subplots(1, 2, figsize=(12, 4.5),
                                     gridspec_kw={"width_ratios": [4, 1.3]})
    width = 0.8 / len(table)
    x = np.arange(len(keys))
    for i, row in enumerate(table):
        values = [row[f"{k}_norm"] or 0.0 for k in keys]
        bars = ax.bar(x + (i - (len(table) - 1) / 2) * width, values, width, label=row["variant"])
        ax.bar_label(bars, fmt="%.2f", fontsize=7, padding=1)
    ax.axhline(1.0, color="0.4", linewidth=0.8, linestyle="--")
    ax.set_xticks(x, labels)
    ax.set_ylabel("normalised to HAPC = 1")
    ax.legend()
    ax.grid(axis="y", alpha=0.3)
    sums = [row["sum_norm"] for row in table]
    bars = ax_sum.bar([row["variant"] for row in table], sums,
                      color=[f"C{i}" for i in range(len(table))])
    ax_sum.bar_label(bars, fmt="%.2f", fontsize=8)
    ax_sum.set_title("sum of normalised costs")
    ax_sum.grid(axis="y", alpha=0.3)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def figure_fitness(t: Ticks, labels: RunLabels, path: Path) -> None:
    """The controller's estimated μ against the simulated subject's true μ, one panel per
    channel, with the RMS of their difference."""
    channels = labels.channels
    cols = min(4, len(channels))
    rows = -(-len(channels) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(3.6 * cols, 2.8 * rows), sharex=True,
                             squeeze=False)
    switches = _switches(t)
    for m, ax in enumerate(axes.ravel()):
        if m >= len(channels):
            ax.set_visible(False)
            continue
        ax.plot(t.time, t.fitness[:, m], label="estimated μ")
        ax.plot(t.time, t.true_fitness[:, m], "--", label="true μ")
        miss = np.sqrt(np.mean((t.fitness[:, m] - t.true_fitness[:, m]) ** 2))
        ax.set_title(f"{channels[m]} (RMS error {miss:.2g})", fontsize=9)
        _mark(ax, switches)
        ax.grid(alpha=0.3)
        if m % cols == 0:
            ax.set_ylabel("fitness μ")
        if m >= len(channels) - cols:
            ax.set_xlabel("time (s)")
    axes[0, 0].legend(fontsize=8)
    fig.suptitle(f"{labels.name}: the controller's muscle model vs the subject's "
                 "muscles")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


# A run's figures: file, drawing function, and the Ticks fields it draws from.
RUN_FIGURES: tuple[tuple[str, Callable[[Ticks, RunLabels, Path], None], tuple[str, ...]], ...] = (
    ("fig3_adaptation.png", figure_fig3,
     ("time", "cycle", "stiffness", "exo_torque", "err", "gamma", "fitness", "pulse_width")),
    ("path.png", figure_path, ("cycle", "q")),
    ("joints.png", figure_joints, ("time", "q", "q_ref")),
    ("fitness.png", figure_fitness, ("time", "fitness", "true_fitness")),
)


def run_figures(labels: RunLabels, missing: Mapping[str, Sequence[str]]
                ) -> tuple[list[tuple[str, Callable[[Ticks, RunLabels, Path], None]]], list[str]]:
    """The figures a run has (fitness.png only where the subject's true muscles differ from
    the controller's model: a scenario with true_muscle_overrides) that its data can draw,
    and a one-line note for each it cannot (`missing`: Ticks field → what is missing)."""
    drawable, notes = [], []
    for name, draw, fields in RUN_FIGURES:
        if name == "fitness.png" and not labels.true_muscles_differ:
            continue
        lacking = list(dict.fromkeys(m for f in fields for m in missing.get(f, ())))
        if lacking:
            notes.append(f"{name} not drawn: missing {'; '.join(lacking)}")
        else:
            drawable.append((name, draw))
    return drawable, notes


def draw_run_figures(out: Path, t: Ticks, labels: RunLabels,
                     missing: Mapping[str, Sequence[str]]) -> tuple[list[Path], list[str]]:
    """Every figure of `run_figures` into `out`; returns their paths and the notes."""
    drawable, notes = run_figures(labels, missing)
    files = []
    for name, draw in drawable:
        files.append(out / name)
        draw(t, labels, files[-1])
    return files, notes


def write_figures(out: Path, t: Ticks, loaded: LoadedScenario) -> list[Path]:
    """All figures of a simulated run into `out` (its ticks hold every field); returns their
    paths."""
    return draw_run_figures(out, t, run_labels(loaded), {})[0]
