"""A rig session's recording: ticks.csv and cycles.csv with the columns of `hapc simulate` plus
the rig's own (timing, faults, what the devices received and delivered, the controller's K, γ
and ILC errors, so the figures can be remade from the folder), written while the session runs
and flushed at least once a second; and the summary and figures made from the folder."""

from __future__ import annotations

import json
import sys
from collections import deque
from pathlib import Path

import numpy as np

from hapc_drake.config.scenario import LoadedScenario
from hapc_drake.ports import JOINT_NAMES, LEGS
from hapc_drake.results.session_figure import draw_session_figure
from hapc_drake.results.tables import (
    Ticks,
    cycle_header,
    cycle_row,
    metrics,
    tick_table,
    ticks_from_signals,
)
from hapc_drake.results.ticks_csv import controller_columns, ticks_from_csv
from hapc_drake.rig.recorder import IncrementalCsv
from hapc_drake.rig.runner import LATE_AFTER_S
from hapc_drake.rig.tick_probe import UNKNOWN, TickShare

# The controller's outputs and the station's a tick row is made of.
CONTROLLER_SIGNALS = ("tracking", "gait", "exo.telemetry", "fes.telemetry", "fes.fitness",
                      "r_fesb", "exo.torque", "fes.pulse_width")
STATION_SIGNALS = ("fes.delivered", "exo.torque_measured", "rig.exo_torque_sent")
# What the session report reads of ticks.csv: the metrics' and the OpenSim files' fields.
REPORT_FIELDS = ("time", "q", "err", "exo_torque", "pulse_width", "activation", "fitness",
                 "cycle")


def rig_columns(channels: list[str]) -> list[str]:
    """The columns a session adds after those of `hapc simulate`'s ticks.csv."""
    return (["tick", "late_ms", "skipped_before", "latency_ms", "data_age_ms", "gap_ms",
             "cpu_ms", "runqueue_ms", "threads_ms", "steal_ms", "major_faults", "late_cause"]
            + [f"exo_torque_sent_{j}" for j in JOINT_NAMES]
            + [f"exo_torque_measured_{j}" for j in JOINT_NAMES]
            + [f"pw_delivered_{m}" for m in channels]
            + [name for names in controller_columns(channels).values() for name in names]
            + ["fault", "fault_channel"])


class SessionRecorder:
    """Writes a session's ticks.csv and cycles.csv tick by tick (see module docstring)."""

    def __init__(self, out: Path, loaded: LoadedScenario):
        self._channels = list(loaded.scenario.channels)
        self._k = len(self._channels)
        self._ticks_csv: IncrementalCsv | None = None
        self._cycles_header, self._groups, self._group_names = cycle_header(self._channels)
        self._cycles_csv = IncrementalCsv(out / "cycles.csv", self._cycles_header)
        self._out = out
        self._recent: deque[tuple[float, dict]] = deque(maxlen=3)
        self._start: list[float | None] = [None, None]  # t_start of each leg's current cycle
        self._done = [0, 0]  # cycles completed per leg
        self._pending: list[tuple[int, int, float]] = []  # (leg, cycle, t_start): row next tick
        self.rows = 0

    def append(self, time_s: float, signals: dict[str, np.ndarray], timing, fault,
               data_age_s: float, share: TickShare = UNKNOWN,
               late_cause: str | None = None) -> None:
        """One tick: the logged ports' values (1-D each), the runner's timing, the fault, the
        age (s) of the exo data behind the torque set-points this tick sent, where the loop's
        time went since the tick before and, for a late tick, its cause."""
        rows = {name: np.asarray(v, dtype=float)[None, :] for name, v in signals.items()}
        t = ticks_from_signals(np.array([time_s]), rows, self._k)
        header, columns = tick_table(t, self._channels)
        if self._ticks_csv is None:
            self._ticks_csv = IncrementalCsv(self._out / "ticks.csv",
                                             header + rig_columns(self._channels))
        values = [c[0].item() if isinstance(c[0], np.generic) else c[0] for c in columns]
        values += [timing.n, 1e3 * timing.late_s, timing.skipped_before, 1e3 * timing.latency_s,
                   1e3 * data_age_s, 1e3 * timing.gap_s, 1e3 * share.own_cpu_s,
                   1e3 * share.runqueue_s, 1e3 * share.threads_s, 1e3 * share.steal_s,
                   share.major_faults, late_cause or ""]
        values += list(signals["rig.exo_torque_sent"]) + list(signals["exo.torque_measured"])
        values += list(signals["fes.delivered"])
        values += (list(t.stiffness[0]) + list(t.rms_exo[0]) + list(t.rms_fes[0])
                   + list(t.gamma[0].ravel()) + [int(c) for c in t.complete[0].ravel()])
        values += [fault.code, "" if fault.channel is None else fault.channel]
        self._ticks_csv.append([float(v) if isinstance(v, np.floating) else v for v in values])
        self.rows += 1
        self._cycles(time_s, rows, t)

    def _cycles(self, time_s: float, rows: dict, t: Ticks) -> None:
        """A cycle's row is complete one tick after its end (the laws' inputs show then)."""
        self._recent.append((time_s, rows))
        if self._pending:
            window = self._window()  # [end − 1, end, end + 1]
            for leg, z, t_start in self._pending:
                self._cycles_csv.append(cycle_row(window, leg, z, t_start, 1, self._groups,
                                                  self._group_names))
            self._pending.clear()
        for leg in range(len(LEGS)):
            if self._start[leg] is None:
                self._start[leg] = time_s
            done = int(t.cycle[0, leg])
            if done > self._done[leg]:
                if len(self._recent) >= 2:
                    self._pending.append((leg, self._done[leg], self._start[leg]))
                self._done[leg], self._start[leg] = done, time_s

    def _window(self) -> Ticks:
        """The last three ticks as a table (the one before a cycle's end, its end, after)."""
        times = np.array([r[0] for r in self._recent])
        names = self._recent[0][1].keys()
        stacked = {n: np.vstack([r[1][n] for r in self._recent]) for n in names}
        return ticks_from_signals(times, stacked, self._k)

    def close(self) -> None:
        """Flush and close both files."""
        for f in (self._ticks_csv, self._cycles_csv):
            if f is not None and not f.closed:
                f.close()


def write_session_report(folder: Path, loaded: LoadedScenario, rig_summary: dict,
                         animation: bool = True) -> dict:
    """summary.json and the figures of a session, made from its folder's ticks.csv with the
    reader and the figures `hapc plot` uses (a figure the folder cannot draw is said on
    stderr), and animation.html unless not `animation`. Raises ValueError if ticks.csv lacks
    what the summary (or the animation) needs."""
    from hapc_drake.results.opensim_files import write_opensim_files
    from hapc_drake.results.plots import draw_run_figures, run_labels

    channels = list(loaded.scenario.channels)
    read = ticks_from_csv(folder, channels)
    read.require(REPORT_FIELDS + (("q_ref",) if animation else ()))
    t = read.ticks
    whole_run = None
    if len(t.time) >= 2:
        # No true muscle state on the rig: only a simulated subject has one.
        whole_run = metrics(t, channels, np.ones(len(t.time), dtype=bool), truth=False)
    summary = {
        "scenario": loaded.scenario.name,
        "variant": loaded.scenario.controller.variant,
        "units": {"rms_tracking_error_deg": "deg", "rms_exo_torque_nm": "N·m",
                  "rms_stimulation_us": "µs", "mean_fatigue": "1 − μ (controller estimate)"},
        "cycles_completed": {leg: int(t.cycle[-1, i]) for i, leg in enumerate(LEGS)},
        "whole_run": whole_run,
        "rig": rig_summary,
    }
    (folder / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    if len(t.time) >= 2:
        _, notes = draw_run_figures(folder, t, run_labels(loaded), read.missing)
        for note in notes:
            print(f"hapc: note: {folder}: {note}", file=sys.stderr)
        s = loaded.scenario
        draw_session_figure(folder, channels, 1e3 * LATE_AFTER_S, round(
            1e3 * (s.rig.exo.stale_after_s - 1.0 / s.controller.rate_hz), 3))
        write_opensim_files(folder, t, loaded)  # the joints the exo measured, as a motion
        if animation:  # the session in the browser, as every results folder
            from hapc_drake.animation.recording import write_animation

            write_animation(folder, t, loaded)
    return summary
