"""`hapc replay DIR --view`: a finished session folder's ticks.csv played through the live
view at real time (× speed). Each row becomes the same `Snapshot` a live tick does; playback
starts when the first browser page opens (so it is seen from its start) and stops at the last
row, which stays on the page with "replay finished" until Ctrl-C; Stop ends it early."""

from __future__ import annotations

import json
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hapc_drake.cli.common import CommandError, UsageError
from hapc_drake.config.scenario import LoadedScenario, load_scenario
from hapc_drake.results.ticks import Ticks
from hapc_drake.results.ticks_csv import SUMMARY, TICKS, read_table, ticks_from_csv
from hapc_drake.rig.live_view import LiveView
from hapc_drake.rig.view.server import ViewServerError
from hapc_drake.rig.view.snapshot import (
    NO_FAULT,
    Snapshot,
    Status,
    channel_legs,
    snapshot_from_ticks,
)

SCENARIO = "scenario.yaml"
NEEDED = ("time", "q", "q_ref", "err")  # what the page cannot draw without
POLL_S = 0.01  # the playback's step: one controller period of the bundled scenarios


@dataclass(frozen=True)
class Recording:
    """A session folder read back: its per-tick table and each row's session status."""

    folder: Path
    loaded: LoadedScenario
    ticks: Ticks
    late_ticks: np.ndarray  # missed deadlines up to each row (0 where not recorded)
    tick_numbers: np.ndarray  # each row's tick count
    faults: list[str]  # each row's fault code
    fault_messages: dict[str, str]  # code → the first message summary.json gives for it

    def status(self, row: int) -> Status:
        """The status line of row `row`."""
        code = self.faults[row]
        return Status(late_ticks=int(self.late_ticks[row]), ticks=int(self.tick_numbers[row]),
                      fault_code=code, fault_message=self.fault_messages.get(code, ""),
                      devices={"replay": str(self.folder)})


def read_recording(folder: Path) -> Recording:
    """`folder`'s scenario.yaml and ticks.csv (a rig session's, or any results folder's);
    UsageError / CommandError naming what is missing."""
    if not folder.is_dir():
        raise UsageError(f"{folder}: not a folder; give a rig session's folder (hapc rig)")
    for name in (TICKS, SCENARIO):
        if not (folder / name).is_file():
            raise CommandError(f"{folder}: has no {name}: not a results folder (hapc rig "
                               f"writes {TICKS} and {SCENARIO})")
    loaded = load_scenario(str(folder / SCENARIO))
    try:
        read = ticks_from_csv(folder, list(loaded.scenario.channels))
        read.require(NEEDED)
    except ValueError as err:
        raise CommandError(f"cannot replay: {err}") from None
    _, columns, rows = read_table(folder / TICKS)
    ticks = _column(columns, "tick", rows)
    return Recording(
        folder=folder, loaded=loaded, ticks=read.ticks,
        late_ticks=np.cumsum(_late(columns, rows)).astype(int),
        tick_numbers=ticks.astype(int) if "tick" in columns else np.arange(1, rows + 1),
        faults=[c or NO_FAULT for c in columns.get("fault", [NO_FAULT] * rows)],
        fault_messages=_fault_messages(folder))


def _column(columns: dict[str, list[str]], name: str, rows: int) -> np.ndarray:
    """A numeric column (0 where absent or not a number: a simulation's folder has none)."""
    try:
        return np.array(columns[name], dtype=float)
    except (KeyError, ValueError):
        return np.zeros(rows)


def _late(columns: dict[str, list[str]], rows: int) -> np.ndarray:
    """1 for each row whose tick ran late: `missed` (0/1) where the file has it, else from
    `late_ms` and `skipped_before` as the runner counts a late tick; 0 where neither is."""
    if "missed" in columns:
        return _column(columns, "missed", rows)
    if "late_ms" not in columns:
        return np.zeros(rows)
    from hapc_drake.rig.runner import LATE_AFTER_S

    late_ms, skipped = _column(columns, "late_ms", rows), _column(columns, "skipped_before",
                                                                   rows)
    return ((skipped > 0) | (late_ms > 1e3 * LATE_AFTER_S)).astype(float)


def _fault_messages(folder: Path) -> dict[str, str]:
    """The faults' messages from summary.json (rig.faults), by code; {} when it has none."""
    try:
        faults = json.loads((folder / SUMMARY).read_text(encoding="utf-8"))["rig"]["faults"]
        messages: dict[str, str] = {}
        for fault in faults:
            messages.setdefault(str(fault["code"]), str(fault.get("message", "")))
        return messages
    except (OSError, ValueError, KeyError, TypeError):
        return {}


class Playback:
    """Publishes a recording's rows to a view as the (scaled) wall clock reaches them."""

    def __init__(self, recording: Recording, view: LiveView, speed: float = 1.0) -> None:
        """Play `recording` on `view` at `speed` × real time."""
        if not speed > 0:
            raise UsageError(f"--speed must be > 0 (got {speed})")
        self.recording, self.view, self.speed = recording, view, speed
        self._legs = channel_legs(list(recording.loaded.scenario.channels))
        self._trail_rows = view.trail_ticks  # rows skipped past it would not be seen
        self.stop = threading.Event()

    def run(self) -> None:
        """Wait for the first page, then play to the end (or until `stop`) and say so."""
        while not self.view.page_seen.wait(0.1):
            if self.stop.is_set():
                return
        time_s = self.recording.ticks.time
        start, row = time.monotonic(), 0
        while row < len(time_s) and not self.stop.is_set():
            now_s = time_s[0] + (time.monotonic() - start) * self.speed
            due = int(np.searchsorted(time_s, now_s, side="right"))
            for r in range(max(row, due - self._trail_rows), due):  # the trail's rows only
                self.view.publish_snapshot(self.snapshot(r))
            row = max(row, due)
            self.stop.wait(POLL_S)
        shown = time_s[max(row, 1) - 1]
        how = "stopped by the operator" if self.stop.is_set() else "finished"
        self.view.finish(f"replay {how} at t = {shown:.2f} s ({self.recording.folder}); "
                         "Ctrl-C in the terminal stops serving")

    def snapshot(self, row: int) -> Snapshot:
        """Row `row` as the view's snapshot."""
        return snapshot_from_ticks(self.recording.ticks, row, self._legs,
                                   self.recording.status(row))


def _say(text: str) -> None:
    """A line on stdout at once (a pipe reads the URL before Ctrl-C)."""
    print(text, flush=True)


def serve_replay(folder: Path, *, speed: float = 1.0, port: int | None = None,
                 say: Callable[[str], None] = _say) -> int:
    """Serve `folder`'s replay on the live view until Ctrl-C (see the module docstring)."""
    recording = read_recording(folder)
    view = LiveView(recording.loaded, port=port, title=f"HAPC replay — {folder.name}")
    playback = Playback(recording, view, speed)
    view.on_stop(playback.stop.set)
    try:
        view.start()
    except ViewServerError as err:
        raise CommandError(str(err)) from None
    player = threading.Thread(target=playback.run, name="hapc replay", daemon=True)
    try:
        say(f"replaying {folder / TICKS} ({len(recording.ticks.time)} ticks, × {speed:g}) at "
            f"{view.url} (open it in a browser: playback starts then, and stops at the end; "
            "Ctrl-C stops serving)")
        player.start()
        while True:
            time.sleep(0.2)
    except KeyboardInterrupt:
        say("stopped serving")
    finally:
        playback.stop.set()
        view.close()
    return 0

