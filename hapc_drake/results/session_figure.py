"""The figure an operator asks for after a rig session (`rig_session.png`): each tick's
latency and lateness over time against the exo link's budget, the exo torque the controller
commanded against the set-point sent and the torque measured, and the pulse widths commanded
against those delivered; late ticks (with their causes counted in the title) and faults marked
on every panel. Made from ticks.csv."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only; no display needed
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from hapc_drake.ports import JOINT_NAMES  # noqa: E402
from hapc_drake.results.plots import duration, note, save, title_width, wrapped  # noqa: E402
from hapc_drake.results.ticks_csv import read_table  # noqa: E402

FIGURE = "rig_session.png"
DPI = 90
LATE_COLOUR, FAULT_COLOUR = "#e69f00", "#d62728"
COMMANDED, SENT, MEASURED = ("#0072b2", "-"), ("#009e73", "--"), ("#cc79a7", ":")


def _numbers(columns: dict[str, list[str]], name: str) -> np.ndarray:
    return np.array(columns[name], dtype=float)


def _mark(ax, late_t: np.ndarray, fault_t: float | None) -> None:
    """Late ticks as thin orange lines, the fault as a red one."""
    for t in late_t:
        ax.axvline(t, color=LATE_COLOUR, lw=0.6, alpha=0.7, zorder=0)
    if fault_t is not None:
        ax.axvline(fault_t, color=FAULT_COLOUR, lw=1.5, zorder=0)


def _causes(columns: dict[str, list[str]]) -> str:
    """": vm 2, machine 1" — the late ticks by cause (ticks.csv's `late_cause`), or ""."""
    causes = [c for c in columns.get("late_cause", []) if c]
    counts = {c: causes.count(c) for c in dict.fromkeys(causes)}
    return (": " + ", ".join(f"{c} {n}" for c, n in counts.items())) if counts else ""


def _latency_panel(ax, t: np.ndarray, columns: dict[str, list[str]], late_allowed_ms: float
                   ) -> None:
    """Each tick's latency and lateness against the lateness the exo link allows, the scale
    kept to the data when the allowance lies far above it (said in its label)."""
    latency, lateness = _numbers(columns, "latency_ms"), _numbers(columns, "late_ms")
    ax.plot(t, latency, color=COMMANDED[0], lw=0.8, label="latency (due → step end)")
    ax.plot(t, lateness, color=LATE_COLOUR, lw=0.8, label="lateness (work started after due)")
    top = float(np.nanmax(np.concatenate([latency, lateness, [1.0]])))
    if late_allowed_ms <= 3.0 * top:
        ax.axhline(late_allowed_ms, color="#555555", ls="--", lw=1.0,
                   label=f"lateness the Exo-H3 link allows ({late_allowed_ms:g} ms)")
    else:
        ax.set_ylim(top=1.6 * top)  # room for the legend
        ax.plot([], [], color="#555555", ls="--", lw=1.0,
                label=f"lateness the Exo-H3 link allows: {late_allowed_ms:g} ms, above the scale")
    for colour, label in ((LATE_COLOUR, "a late tick (vertical line)"),
                          (FAULT_COLOUR, "the fault (vertical line)")):
        ax.plot([], [], linestyle="none", marker="|", markersize=12, markeredgewidth=2.0,
                color=colour, label=label)


def _idle(ax, series: list[np.ndarray], what: str) -> None:
    """Say so on `ax` where every series is 0 throughout (nothing was commanded)."""
    if all(not np.any(s) for s in series):
        note(ax, f"{what} 0 throughout the session", width=22)


def session_figure(folder: Path, channels: list[str], late_after_ms: float,
                   late_allowed_ms: float) -> Figure | None:
    """The session figure from `folder`'s ticks.csv (None when it has fewer than 2 rows or
    lacks the session's columns): `late_after_ms` is the lateness from which a tick counts as
    late, `late_allowed_ms` the lateness the exo link's budget allows (the budget less a
    period)."""
    _, columns, rows = read_table(folder / "ticks.csv")
    if rows < 2 or "late_ms" not in columns:  # too short, or not a session's ticks.csv
        return None
    t = _numbers(columns, "time")
    late = (_numbers(columns, "late_ms") > late_after_ms) | (
        _numbers(columns, "skipped_before") > 0)
    faulted = [i for i, code in enumerate(columns["fault"]) if code not in ("none", "")]
    fault_t = t[faulted[0]] if faulted else None
    fault_code = columns["fault"][faulted[0]] if faulted else None
    n_cols = max(len(JOINT_NAMES), len(channels), 1)
    fig = plt.figure(figsize=(4.0 * n_cols, 10.0), layout="constrained")
    grid = fig.add_gridspec(3, n_cols)
    ax = fig.add_subplot(grid[0, :])
    _latency_panel(ax, t, columns, late_allowed_ms)
    _mark(ax, t[late], fault_t)
    ax.set(xlabel="session time (s)", ylabel="ms",
           title=f"ticks: {rows} run, {int(late.sum())} late (orange){_causes(columns)}"
                 + (f", fault {fault_code} at {fault_t:.2f} s (red)" if fault_code else ""))
    ax.legend(loc="upper left", ncol=3, fontsize=8)
    for k, joint in enumerate(JOINT_NAMES):
        ax = fig.add_subplot(grid[1, k])
        drawn = []
        for (colour, style), name, label in (
                (COMMANDED, f"exo_torque_{joint}", "commanded"),
                (SENT, f"exo_torque_sent_{joint}", "set-point sent (whole N·m)"),
                (MEASURED, f"exo_torque_measured_{joint}", "measured")):
            if name in columns:
                drawn.append(_numbers(columns, name))
                ax.plot(t, drawn[-1], color=colour, ls=style, lw=1.0, label=label)
        _mark(ax, t[late], fault_t)
        _idle(ax, drawn, "exo torque")
        ax.set(title=f"exo torque, {joint.replace('_', ' ')}", xlabel="s", ylabel="N·m")
        if k == 0:
            ax.legend(fontsize=7, loc="upper left")
    for k, muscle in enumerate(channels):
        ax = fig.add_subplot(grid[2, k])
        drawn = [_numbers(columns, f"pw_{muscle}"), _numbers(columns, f"pw_delivered_{muscle}")]
        ax.plot(t, drawn[0], color=COMMANDED[0], lw=1.0, label="commanded")
        ax.plot(t, drawn[1], color=SENT[0], ls="--", lw=1.0, label="delivered (acknowledged)")
        _mark(ax, t[late], fault_t)
        _idle(ax, drawn, "pulse width")
        ax.set(title=f"pulse width, {muscle}", xlabel="s", ylabel="µs")
        if k == 0:
            ax.legend(fontsize=7, loc="upper left")
    fig.suptitle(wrapped("Rig session: tick timing, exo torque and stimulation over its "
                         f"{duration(t):.3g} s", title_width(fig)))
    return fig


def draw_session_figure(folder: Path, channels: list[str], late_after_ms: float,
                        late_allowed_ms: float, out: Path | None = None) -> Path | None:
    """Draw `rig_session.png` (see `session_figure`) into `out` (default `folder`); None when
    there is nothing to draw."""
    fig = session_figure(folder, channels, late_after_ms, late_allowed_ms)
    return None if fig is None else save(fig, (out or folder) / FIGURE, DPI)
