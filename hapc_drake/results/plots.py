"""Figures of a run, each readable without the README: the analogue of the paper's Fig. 3
(stiffness and assistance, error and γ, fatigue and stimulation over time, the behaviours named
at their switch), the hip–knee path inside its bands, each joint's angle against its reference
point with the error shaded, and the controller's muscle model against the subject's; with the
palette and helpers the comparison's and the sweep's figures share (comparison.plots,
sweeping.plots). Each `*_figure` builds a Figure from the data, each `figure_*` writes one.
Within an axes no two series share colour and line style, and series equal throughout are drawn
once under all their names."""

import textwrap
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only; no display needed
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.colors import to_rgb  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402
from matplotlib.patches import Patch  # noqa: E402
from matplotlib.transforms import ScaledTranslation, blended_transform_factory  # noqa: E402

from hapc_drake.config.scenario import LoadedScenario  # noqa: E402
from hapc_drake.config.subject import channel_side  # noqa: E402
from hapc_drake.config.typed_yaml import short  # noqa: E402
from hapc_drake.controller.reference_path import default_path  # noqa: E402
from hapc_drake.ports import (  # noqa: E402
    JOINT_NAMES,
    JOINTS_OF_LEG,
    LEGS,
    PHASES,
    joint_phase_entry,
)
from hapc_drake.results.ticks import Ticks  # noqa: E402

LEG = "right"  # the paper shows one leg; the other follows the same pattern
DPI = 110
# Okabe and Ito's colour-blind-safe palette, and black.
BLUE, VERMILLION, GREEN, PURPLE = "#0072b2", "#d55e00", "#009e73", "#cc79a7"
ORANGE, SKY, YELLOW, BLACK = "#e69f00", "#56b4e9", "#f0e442", "#000000"
JOINT_COLOURS = {"hip": BLUE, "knee": VERMILLION}
SERIES_COLOURS = (GREEN, PURPLE, ORANGE, SKY, BLUE, VERMILLION, YELLOW, BLACK)
VARIANT_COLOURS = (BLUE, ORANGE, GREEN, PURPLE, VERMILLION, SKY, YELLOW, BLACK)  # one per variant
PHASE_STYLES = {"stance": "-", "swing": "--"}
LEGEND_WIDTH = 30  # characters per line of a legend entry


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


@dataclass(frozen=True)
class Series:
    """One line of a figure: what it is (a name and a part, e.g. a muscle and a phase), its
    values, colour, line style and marker ("" for none)."""

    name: str
    part: str
    y: np.ndarray
    colour: object
    style: str = "-"
    marker: str = ""


def tint(colour: str, white: float = 0.45) -> tuple[float, float, float]:
    """`colour` mixed with a share `white` of white."""
    return tuple(c + (1.0 - c) * white for c in to_rgb(colour))


def wrapped(text: str, width: int) -> str:
    """`text` broken into lines of at most `width` characters."""
    return "\n".join(textwrap.wrap(text, width)) or text


def title_width(fig: Figure, fontsize: float = 12.0) -> int:
    """How many characters of a suptitle fit across `fig` (for `wrapped`)."""
    return max(20, int(fig.get_figwidth() * 72.0 / (0.56 * fontsize)))


def save(fig: Figure, path: Path, dpi: int = DPI) -> Path:
    """Write `fig` as a PNG at `path` and release it; returns the path."""
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path


def _equal(a: np.ndarray, b: np.ndarray) -> bool:
    """Whether two series are equal throughout (NaN where the other has NaN)."""
    return a.shape == b.shape and bool(np.array_equal(a, b, equal_nan=True))


def merged(series: Sequence[Series]) -> list[list[Series]]:
    """The series in groups of those equal throughout, in order of first appearance."""
    groups: list[list[Series]] = []
    for s in series:
        home = next((g for g in groups if _equal(g[0].y, s.y)), None)
        if home is None:
            groups.append([s])
        else:
            home.append(s)
    return groups


def group_label(group: Sequence[Series]) -> str:
    """'quadriceps_r stance' for one series; for series equal throughout, all their names and
    parts ('quadriceps_r, hamstrings_r: stance, swing (equal)')."""
    if len(group) == 1:
        return f"{group[0].name} {group[0].part}".strip()
    parts: dict[str, list[str]] = {}
    for s in group:
        parts.setdefault(s.name, []).append(s.part)
    kinds = {tuple(p) for p in parts.values()}
    if len(kinds) == 1:
        shared = ", ".join(p for p in kinds.pop() if p)
        return f"{', '.join(parts)}{': ' + shared if shared else ''} (equal)"
    return " = ".join(f"{n} {' & '.join(p)}".strip() for n, p in parts.items()) + " (equal)"


def draw_series(ax, x: np.ndarray, series: Sequence[Series], width: float = 2.6) -> None:
    """The series over `x`, those equal throughout once under all their names, each narrower
    than the one drawn before it, so that where two coincide for a while both show."""
    for i, group in enumerate(merged(series)):
        s = group[0]
        ax.plot(x, s.y, linestyle=s.style, marker=s.marker or None, markersize=4,
                color=s.colour, linewidth=max(width * 0.8**i, 0.8),
                label=wrapped(group_label(group), LEGEND_WIDTH))


def legend_right(ax, *twins) -> None:
    """One legend for `ax` and its `twins`, outside on the right, past a twin's axis (FIG3's
    layout leaves the room)."""
    handles, labels = [], []
    for a in (ax, *twins):
        more, names = a.get_legend_handles_labels()
        handles, labels = handles + more, labels + names
    if handles:
        shift = ScaledTranslation(0.9, 0.0, ax.figure.dpi_scale_trans)
        ax.legend(handles, labels, loc="upper left", bbox_to_anchor=(1.0, 1.0),
                  bbox_transform=ax.transAxes + shift, fontsize=7.5, borderaxespad=0.0)


def note(ax, text: str, width: int = 60) -> None:
    """A note in the middle of an axes (what is not drawn there, and why), in lines of at most
    `width` characters."""
    ax.text(0.5, 0.5, wrapped(text, width), transform=ax.transAxes, ha="center", va="center",
            fontsize=9, color="0.25", bbox={"boxstyle": "round", "fc": "white", "ec": "0.7"})


def duration(time: np.ndarray) -> float:
    """How long ticks at `time` cover: first to last, and one tick's period."""
    return float(time[-1] - time[0] + (time[1] - time[0] if len(time) > 1 else 0.0))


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


def behaviour_spans(t: Ticks, names: Sequence[str]) -> list[tuple[str, float, float]]:
    """Each stretch of one behaviour: its name, and the times of its first and last tick."""
    changes = np.flatnonzero(np.diff(t.behaviour) != 0) + 1
    starts = np.concatenate([[0], changes]).astype(int)
    stops = np.concatenate([changes, [len(t.time)]]).astype(int) - 1
    out = []
    for a, b in zip(starts, stops, strict=True):
        k = int(t.behaviour[a])
        out.append((names[k] if 0 <= k < len(names) else f"behaviour {k}", t.time[a], t.time[b]))
    return out


def mark_behaviours(ax, spans: Sequence[tuple[str, float, float]], named: bool) -> None:
    """Each switch of behaviour as a dotted line; with `named`, the behaviours' names on
    either side of it."""
    where = blended_transform_factory(ax.transData, ax.transAxes)
    box = {"boxstyle": "round,pad=0.2", "fc": "white", "ec": "0.6", "alpha": 0.9}
    for (before, _, _), (after, start, _) in zip(spans, spans[1:], strict=False):
        ax.axvline(start, color="0.35", linestyle=":", linewidth=1.5)
        if named:
            ax.text(start, 0.97, f"{before} ", transform=where, ha="right", va="top",
                    fontsize=8, bbox=box)
            ax.text(start, 0.97, f" {after}", transform=where, ha="left", va="top",
                    fontsize=8, bbox=box)


def spans_text(spans: Sequence[tuple[str, float, float]]) -> str:
    """'behaviours: high_error 0.0–35.1 s, low_error 35.2–40.0 s (dotted line: the switch)'."""
    if len(spans) < 2:
        return ""
    return ("behaviours: " + ", ".join(f"{n} {a:.1f}–{b:.1f} s" for n, a, b in spans)
            + " (dotted line: the switch)")


def _leg_channels(labels: RunLabels) -> list[int]:
    """The indices of the stimulated channels on the leg Fig. 3 shows."""
    return [m for m, c in enumerate(labels.channels) if channel_side(c) == LEG]


def _stiffness_panel(ax, t: Ticks, leg: int, col: int) -> None:
    """K per phase of one joint, and its RMS exo torque per cycle on a twin axis."""
    kind, j = ("hip", "knee")[col], JOINTS_OF_LEG[leg][col]
    colour = JOINT_COLOURS[kind]
    draw_series(ax, t.time, [
        Series("K", phase, t.stiffness[:, joint_phase_entry(p, j)],
               colour if p == 0 else tint(colour), PHASE_STYLES[phase])
        for p, phase in enumerate(PHASES)])
    ax.set_ylabel("exo stiffness K (N·m/rad)")
    twin = ax.twinx()
    mid, rms = _per_cycle(t, t.exo_torque[:, j], leg)
    draw_series(twin, mid, [Series("RMS exo torque per cycle", "", rms, BLACK, "none", "o")],
                width=1.0)
    twin.set_ylabel("RMS exo torque per cycle (N·m)")
    legend_right(ax, twin)
    ax.set_title(f"(a) {LEG} {kind}: exo stiffness K and the assistance given", fontsize=10)


def _error_panel(ax, t: Ticks, leg: int) -> None:
    """RMS path error per cycle of the leg's hip and knee."""
    mid, rms = _per_cycle(t, np.rad2deg(t.err[:, JOINTS_OF_LEG[leg]]), leg)
    draw_series(ax, mid, [Series(f"{LEG} {kind}", "", rms[:, col], JOINT_COLOURS[kind], "-",
                                 "os"[col]) for col, kind in enumerate(("hip", "knee"))],
                width=1.4)
    ax.set_ylabel("RMS path error per cycle (deg)")
    legend_right(ax)
    ax.set_title("(b) tracking error: RMS of ε per gait cycle", fontsize=10)


def _muscle_colour(i: int) -> str:
    """The colour of the leg's i-th stimulated muscle in Fig. 3."""
    return SERIES_COLOURS[i % len(SERIES_COLOURS)]


def _muscle_series(labels: RunLabels, values: Callable[[int], np.ndarray],
                   marker: str = "") -> list[Series]:
    """One series per stimulated muscle of the leg, `values(m)` for channel m, in its colour."""
    return [Series(labels.channels[m], "", values(m), _muscle_colour(i), "-", marker)
            for i, m in enumerate(_leg_channels(labels))]


def _gamma_panel(ax, t: Ticks, labels: RunLabels) -> None:
    """γ per stimulated muscle of the leg and phase (swing dashed, lighter)."""
    draw_series(ax, t.time, [
        Series(labels.channels[m], phase, t.gamma[:, p, m],
               _muscle_colour(i) if p == 0 else tint(_muscle_colour(i)), PHASE_STYLES[phase])
        for i, m in enumerate(_leg_channels(labels)) for p, phase in enumerate(PHASES)])
    ax.set_ylim(-0.05, 1.05)
    ax.set_ylabel("FES ILC gain γ")
    legend_right(ax)
    ax.set_title("(b) adaptation of γ per muscle and phase", fontsize=10)


def _fatigue_panel(ax, t: Ticks, labels: RunLabels) -> None:
    """The estimated fatigue 1 − μ per stimulated muscle of the leg."""
    draw_series(ax, t.time, _muscle_series(labels, lambda m: 1.0 - t.fitness[:, m]))
    ax.set_ylabel("estimated fatigue 1 − μ")
    legend_right(ax)
    ax.set_title("(c) muscle fatigue (the controller's estimate)", fontsize=10)


def _stimulation_panel(ax, t: Ticks, labels: RunLabels, leg: int) -> None:
    """RMS pulse width per cycle per stimulated muscle of the leg."""
    mid, rms = _per_cycle(t, t.pulse_width, leg)
    draw_series(ax, mid, _muscle_series(labels, lambda m: rms[:, m], marker="o"), width=1.4)
    ax.set_ylabel("RMS pulse width per cycle (µs)")
    legend_right(ax)
    ax.set_title("(c) stimulation: RMS pulse width per gait cycle", fontsize=10)


# Fig. 3's panels in a 17 × 11.5 in figure (set by hand: a layout engine costs seconds): each
# column 1 in for the axis labels, 4.5 in of plot, 0.9 in for a twin's axis and 2.1 in for the
# legend; 1 in above for the titles, 0.6 in below.
FIG3_GRID = {"left": 1.0 / 17, "right": 14.0 / 17, "wspace": 4.0 / 4.5, "top": 1 - 1.0 / 11.5,
             "bottom": 0.6 / 11.5, "hspace": 0.28}


def fig3_figure(t: Ticks, labels: RunLabels) -> Figure:
    """Fig. 3 for one leg over time: (a) K per phase and the RMS assistance per cycle, hip and
    knee apart; (b) the RMS path error per cycle and γ per muscle and phase; (c) the fatigue
    and the RMS pulse width per cycle; the behaviours named at their switch."""
    leg = LEGS.index(LEG)
    spans = behaviour_spans(t, labels.behaviours)
    fig, axes = plt.subplots(3, 2, figsize=(17, 11.5), sharex=True, gridspec_kw=FIG3_GRID)
    _stiffness_panel(axes[0, 0], t, leg, 0)
    _stiffness_panel(axes[0, 1], t, leg, 1)
    _error_panel(axes[1, 0], t, leg)
    _gamma_panel(axes[1, 1], t, labels)
    _fatigue_panel(axes[2, 0], t, labels)
    _stimulation_panel(axes[2, 1], t, labels, leg)
    cycles = int(np.nanmax(t.cycle[:, leg]) - np.nanmin(t.cycle[:, leg]))
    lines = [f"{labels.name} — {labels.variant}, {LEG} leg", spans_text(spans)]
    if cycles == 0:
        lines.append(f"no gait cycle of the {LEG} leg completed in these "
                     f"{duration(t.time):.3g} s: no RMS per cycle, and K and γ keep "
                     "their starting values")
        for ax in (axes[1, 0], axes[2, 1]):
            note(ax, "no completed gait cycle to take an RMS over")
    if not _leg_channels(labels):
        for ax in (axes[1, 1], axes[2, 0], axes[2, 1]):
            note(ax, f"no stimulated muscle on the {LEG} leg")
    for row, panels in enumerate(axes):
        for ax in panels:
            mark_behaviours(ax, spans, named=row == 0)
            ax.grid(alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("time (s)")
    fig.suptitle("\n".join(wrapped(s, title_width(fig)) for s in lines if s))
    return fig



def distance_to_path(points: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Distance from each point (x, y) to the closed polyline through `points` (same units)."""
    closed = np.vstack([points, points[:1]])
    best = np.full(x.shape, np.inf)
    for a, b in zip(closed[:-1], closed[1:], strict=True):
        d = b - a
        along = np.clip(((x - a[0]) * d[0] + (y - a[1]) * d[1]) / (d @ d), 0.0, 1.0)
        best = np.fmin(best, np.hypot(x - a[0] - along * d[0], y - a[1] - along * d[1]))
    return best


def late_cycles(t: Ticks, labels: RunLabels, leg: int) -> list[tuple[str, np.ndarray | None]]:
    """Per behaviour, the leg's last whole cycle within it (hip, knee in degrees), None where
    the run has none."""
    ends = np.flatnonzero(np.diff(t.cycle[:, leg]) > 0) + 1
    joints = JOINTS_OF_LEG[leg]
    out = []
    for b, behaviour in enumerate(labels.behaviours):
        inside = [(start, stop) for start, stop in zip(ends, ends[1:], strict=False)
                  if t.behaviour[start] == b and t.behaviour[stop - 1] == b]
        if inside:  # from the cycle's first tick to the next cycle's first: the loop closes
            start, stop = inside[-1]
            out.append((behaviour, np.rad2deg(t.q[start:stop + 1][:, joints])))
        else:
            out.append((behaviour, None))
    return out


def _path_limits(ref: np.ndarray, radius: float, cycles: list) -> tuple[np.ndarray, np.ndarray]:
    """The lower and upper corners (deg) of what the path figure shows: the bands and the
    cycles drawn, with a margin."""
    drawn = [ref - radius, ref + radius] + [q for leg in cycles for _, q in leg if q is not None]
    every = np.vstack(drawn)
    return np.nanmin(every, axis=0) - 3.0, np.nanmax(every, axis=0) + 3.0


def path_figure(t: Ticks, labels: RunLabels) -> Figure:
    """Hip–knee plane per leg: the reference path inside its dead band and FES band (every
    point within r of the path, shaded, so the bands stay whole at the corners), and one late
    cycle of each behaviour."""
    ref = np.rad2deg(default_path().points)
    closed = np.vstack([ref, ref[:1]])
    radii = sorted({labels.r_db_deg, max(labels.r_fesb0_deg, labels.r_db_deg)})
    cycles = [late_cycles(t, labels, leg) for leg in range(len(LEGS))]
    low, high = _path_limits(ref, radii[-1], cycles)
    grid_x, grid_y = np.meshgrid(np.arange(low[0], high[0], 0.3), np.arange(low[1], high[1], 0.3))
    distance = distance_to_path(ref, grid_x, grid_y)
    bands = [(tint(GREEN, 0.55), GREEN, f"dead band (within {labels.r_db_deg:g}° of the "
              "path): no assistance"),
             (tint(PURPLE, 0.65), PURPLE, wrapped(
                 f"FES band (within r⁰_fesb = {labels.r_fesb0_deg:g}°): FES alone; the "
                 "exoskeleton beyond it (beyond the dead band at a joint without FES)", 60))
             ][:len(radii)]
    width = 4.8
    height = width * (high[1] - low[1]) / (high[0] - low[0])
    fig, axes = plt.subplots(1, len(LEGS), figsize=(2 * width + 0.9, 0.9 * height + 1.9),
                             sharex=True, sharey=True, layout="constrained")
    styles = [(c, s) for s in ("-", "-.") for c in (BLUE, VERMILLION, ORANGE, SKY)]
    for leg, ax in enumerate(axes):
        ax.contourf(grid_x, grid_y, distance, levels=[0.0, *radii], colors=[b[0] for b in bands])
        ax.contour(grid_x, grid_y, distance, levels=radii, colors=[b[1] for b in bands],
                   linewidths=0.7)
        ax.plot(closed[:, 0], closed[:, 1], color=BLACK, linewidth=2.0, label="reference path")
        absent = []
        for b, (behaviour, q) in enumerate(cycles[leg]):
            colour, style = styles[b % len(styles)]
            if q is None:
                absent.append(behaviour)
            else:
                ax.plot(q[:, 0], q[:, 1], color=colour, linestyle=style, linewidth=1.6,
                        label=f"{behaviour}: its last whole cycle")
        if absent:
            ax.text(0.03, 0.03, wrapped(f"no whole cycle of {', '.join(absent)} in this run",
                                        40), transform=ax.transAxes, fontsize=8, color="0.25")
        ax.set(title=f"{LEGS[leg]} leg", xlabel="hip flexion (deg)", xlim=(low[0], high[0]),
               ylim=(low[1], high[1]))
        ax.set_aspect("equal", adjustable="box")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("knee flexion (deg)")
    lines = {label: h for ax in axes for h, label in zip(*ax.get_legend_handles_labels(),
                                                           strict=True)}
    patches = [Patch(facecolor=face, edgecolor=edge, label=name) for face, edge, name in bands]
    fig.legend([*lines.values(), *patches], [*lines, *(p.get_label() for p in patches)],
               loc="outside lower center", ncol=2, fontsize=8)
    fig.suptitle(wrapped("Path control in joint space: the reference path, its bands and the "
                         f"walker's cycles ({labels.name}, {labels.variant})", title_width(fig)))
    return fig



def joint_windows(time: np.ndarray, seconds: float) -> list[tuple[str, np.ndarray]]:
    """The first and the last `seconds` of a run (title, which ticks), or the whole run once
    when it is no longer than both together (the two would repeat each other)."""
    length = duration(time)
    if length <= 2 * seconds:
        return [(f"the whole {length:.3g} s (shorter than 2 × {seconds:g} s: shown once)",
                 np.ones(len(time), dtype=bool))]
    return [(f"first {seconds:g} s", time < time[0] + seconds),
            (f"last {seconds:g} s", time > time[-1] - seconds)]


def _joint_panels(ax, strip, time: np.ndarray, q: np.ndarray, ref: np.ndarray,
                  intended: np.ndarray | None) -> None:
    """A joint's angle q against its reference point q_ref (deg) with the error between them
    shaded, the patient's intended angle where known (a simulation), and the error
    ε = q_ref − q on its own scale in `strip`."""
    ax.fill_between(time, q, ref, color=tint(VERMILLION, 0.3), linewidth=0,
                    label="error ε = q_ref − q (shaded)")
    if intended is not None:
        ax.plot(time, intended, color=GREEN, linestyle="-.", linewidth=1.2,
                label="intended by the patient (their own trajectory)")
    ax.plot(time, q, color=BLACK, linewidth=1.4, label="actual angle q")
    ax.plot(time, ref, color=BLUE, linestyle="--", linewidth=1.4,
            label="reference point q_ref (closest point of the path)")
    err = ref - q
    strip.fill_between(time, 0.0, err, color=tint(VERMILLION, 0.3), linewidth=0)
    strip.plot(time, err, color=VERMILLION, linewidth=0.9, label="ε")
    strip.axhline(0.0, color="0.4", linewidth=0.6)
    strip.text(0.005, 0.92, f"RMS {np.sqrt(np.mean(err ** 2)):.2g}°, max "
               f"{np.max(np.abs(err)):.2g}°", transform=strip.transAxes, va="top", fontsize=7.5)
    strip.set_ylabel("ε (deg)")


def joints_figure(t: Ticks, labels: RunLabels, seconds: float = 6.0) -> Figure:
    """Per joint, over the first and the last seconds of the run (or once over a short run):
    the actual angle against its reference point, the error between them shaded, and the error
    on its own scale below."""
    windows = joint_windows(t.time, seconds)
    width = 7.2 * len(windows) + 1.5
    columns = 2 if len(windows) == 1 else 4  # of the legend: two rows of it on a narrow figure
    fig = plt.figure(figsize=(width, 13.0))
    # set by hand (a layout engine costs seconds): 0.8 in left for the axis labels, 1.0 in
    # above for the titles, 0.9 in below for the time axis and a legend row (0.25 in a row more)
    below = 0.9 + 0.25 * (4 // columns - 1)
    grid = fig.add_gridspec(len(JOINT_NAMES), len(windows), left=0.8 / width,
                            right=1 - 0.2 / width, top=1 - 1.0 / 13, bottom=below / 13,
                            wspace=0.9 / 7.2, hspace=0.22)
    for col, (title, window) in enumerate(windows):
        for j, joint in enumerate(JOINT_NAMES):
            pair = grid[j, col].subgridspec(2, 1, height_ratios=[3.0, 1.2], hspace=0.06)
            ax = fig.add_subplot(pair[0])
            strip = fig.add_subplot(pair[1], sharex=ax)
            _joint_panels(ax, strip, t.time[window], np.rad2deg(t.q[window, j]),
                          np.rad2deg(t.q_ref[window, j]),
                          None if t.q_intended is None else np.rad2deg(t.q_intended[window, j]))
            ax.set_ylabel(f"{joint.replace('_', ' ')} (deg)")
            ax.tick_params(labelbottom=False)
            strip.tick_params(labelbottom=j == len(JOINT_NAMES) - 1)
            for a in (ax, strip):
                a.grid(alpha=0.3)
            if j == 0:
                ax.set_title(title)
        strip.set_xlabel("time (s)")
    handles, names = fig.axes[0].get_legend_handles_labels()
    fig.legend(handles, names, loc="lower center", ncol=columns, fontsize=9,
               bbox_to_anchor=(0.5, 0.004))
    fig.suptitle(wrapped(f"{labels.name} ({labels.variant}): each joint's actual angle against "
                         "its reference point and the patient's intention, the error shaded "
                         "(below: the error on its own scale)", title_width(fig)))
    return fig



VARIANT_COLOURS = (BLUE, ORANGE, GREEN, PURPLE, VERMILLION, SKY, YELLOW, BLACK)  # one per variant


def fitness_figure(t: Ticks, labels: RunLabels) -> Figure:
    """The controller's estimated μ against the simulated subject's true μ, one panel per
    channel, with the RMS of their difference."""
    channels = labels.channels
    cols = min(4, len(channels))
    rows = -(-len(channels) // cols)
    width, height = max(3.8 * cols, 8.0), 3.0 * rows + 2.05
    # set by hand (a layout engine costs seconds): 0.8 in left for the axis labels, 1.1 in above
    # for the titles, 0.95 in below for the time axis and the legend
    fig, axes = plt.subplots(rows, cols, figsize=(width, height), sharex=True, squeeze=False,
                             gridspec_kw={"left": 0.8 / width, "right": 1 - 0.2 / width,
                                          "top": 1 - 1.1 / height, "bottom": 0.95 / height,
                                          "wspace": 0.3, "hspace": 0.35})
    spans = behaviour_spans(t, labels.behaviours)
    for m, ax in enumerate(axes.ravel()):
        if m >= len(channels):
            ax.set_visible(False)
            continue
        ax.plot(t.time, t.fitness[:, m], color=BLUE, linewidth=1.4,
                label="estimated μ (the controller's model)")
        ax.plot(t.time, t.true_fitness[:, m], color=VERMILLION, linestyle="--", linewidth=1.4,
                label="true μ (the simulated subject)")
        miss = np.sqrt(np.mean((t.fitness[:, m] - t.true_fitness[:, m]) ** 2))
        ax.set_title(f"{channels[m]} (RMS difference {miss:.2g})", fontsize=9)
        mark_behaviours(ax, spans, named=False)  # the title names them
        ax.ticklabel_format(axis="y", useOffset=False)
        ax.grid(alpha=0.3)
        if m % cols == 0:
            ax.set_ylabel("fitness μ")
        if m >= len(channels) - cols:
            ax.set_xlabel("time (s)")
    handles, names = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, names, loc="lower center", ncol=2, fontsize=9, bbox_to_anchor=(0.5, 0.004))
    fig.suptitle("\n".join(wrapped(s, title_width(fig)) for s in (
        f"{labels.name}: the controller's muscle model vs the subject's muscles",
        spans_text(spans)) if s))
    return fig



# A run's figures: file, the function that draws it, and the Ticks fields it draws from.
RUN_FIGURES: tuple[tuple[str, Callable[[Ticks, RunLabels], Figure], tuple[str, ...]], ...] = (
    ("fig3_adaptation.png", fig3_figure,
     ("time", "cycle", "stiffness", "exo_torque", "err", "gamma", "fitness", "pulse_width")),
    ("path.png", path_figure, ("cycle", "q")),
    ("joints.png", joints_figure, ("time", "q", "q_ref")),
    ("fitness.png", fitness_figure, ("time", "fitness", "true_fitness")),
)


def run_figures(labels: RunLabels, missing: Mapping[str, Sequence[str]]
                ) -> tuple[list[tuple[str, Callable[[Ticks, RunLabels], Figure]]], list[str]]:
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
    return [save(draw(t, labels), out / name) for name, draw in drawable], notes


def run_figure(name: str, t: Ticks, loaded: LoadedScenario) -> Figure:
    """One figure of a simulated run by its file name (ValueError lists the run's figures)."""
    labels = run_labels(loaded)
    drawable = dict(run_figures(labels, {})[0])
    if name not in drawable:
        raise ValueError(f"{short(name)}: not a figure of this run; its figures: "
                         f"{', '.join(drawable)}")
    return drawable[name](t, labels)


def write_figures(out: Path, t: Ticks, loaded: LoadedScenario) -> list[Path]:
    """All figures of a simulated run into `out` (its ticks hold every field); returns their
    paths."""
    return draw_run_figures(out, t, run_labels(loaded), {})[0]
