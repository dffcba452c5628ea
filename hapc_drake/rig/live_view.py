"""The operator's live view of a rig session in the browser (Bokeh server, see
hapc_drake/rig/view/): the control loop `publish`es every tick, which only keeps the values
(a copy, a few µs, no lock: one deque append); the page's periodic callback, in the server's
own thread, turns the latest of them into a snapshot and draws it ≥ 10 times a second.

    view = LiveView(loaded, devices={"exo": "ok"})
    view.start(); print(view.url)
    view.on_stop(stop.set)           # the page's Stop button
    view.publish(t, signals, status)  # every tick
    view.finish("stopped: safe state reached"); view.close()
"""

from __future__ import annotations

import logging
import sys
import threading
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from hapc_drake.agents.path_tracker import TRACKING
from hapc_drake.config.scenario import LoadedScenario
from hapc_drake.controller.reference_path import default_path
from hapc_drake.ports import JOINT_NAMES
from hapc_drake.rig.view.page import PageMaker, PageSetup
from hapc_drake.rig.view.server import ViewServer
from hapc_drake.rig.view.snapshot import (
    Frame,
    Snapshot,
    Status,
    channel_legs,
    snapshot_from_signals,
)

TRAIL_S = 1.0  # the trail of recent positions on the page covers this much of the session
# While the view serves, a thread holding the GIL hands it over within this when another
# thread waits (CPython's default is 5 ms): a page (re)load is ~80 ms of Python in the server's
# thread, and at 5 ms a hand-off the loop's and the device threads' many GIL waits add up past
# the exo link's 30 ms (measured: stale_exo at session start 2 times in 3, none at 0.5 ms).
GIL_SWITCH_S = 0.0005
STOPPING = "stopping…"

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class _Tick:
    """One published tick as the loop gave it (copied), turned into a snapshot only when a
    page draws it."""

    time_s: float
    signals: dict[str, np.ndarray]
    status: dict

    @cached_property
    def q(self) -> np.ndarray:
        """q = q_ref − ε (rad) from the TRACKING vector (worked out once, for the trail)."""
        tracking = self.signals["tracking"]
        return tracking[TRACKING.ref] - tracking[TRACKING.err]


class LiveView:
    """A rig session's page (see the module docstring): serves while started, until `close`."""

    def __init__(self, loaded: LoadedScenario, *, host: str = "127.0.0.1",
                 port: int | None = None, devices: dict[str, str] | None = None,
                 title: str | None = None) -> None:
        """The view of `loaded`'s session on `host`:`port` (None: the first free port from
        7100; 0: any free port); `devices` is the devices' health shown until a tick's status
        says otherwise."""
        s = loaded.scenario
        self._legs = channel_legs(list(s.channels))
        self._devices = {str(k): str(v) for k, v in (devices or {}).items()}
        self._history: deque[_Tick | Snapshot] = deque(
            maxlen=max(2, round(TRAIL_S * s.controller.rate_hz)))
        self._cache: tuple[object, Frame] | None = None  # (latest item, its frame)
        self._on_stop: Callable[[], object] | None = None
        self._stop_requested = False
        self._stop_error: str | None = None
        self._ended: str | None = None
        self.page_seen = threading.Event()  # set when the first browser page opens
        self._switch_interval: float | None = None  # the one to restore on close
        self.setup = PageSetup(title=title or f"HAPC rig — {s.name}", joints=JOINT_NAMES,
                               channels=tuple(s.channels), path=default_path().points,
                               r_db=float(np.deg2rad(s.controller.r_db_deg)),
                               r_fesb0=float(np.deg2rad(s.controller.r_fesb0_deg)))
        pages = PageMaker(self.setup, self)
        self._server = ViewServer(pages, host=host, port=port, warm_up=pages.prepare)

    # --- the session's side ---------------------------------------------------------------

    @property
    def url(self) -> str:
        """http://HOST:PORT/?token=… — the whole URL to print (known once started)."""
        return self._server.url

    @property
    def scheduling(self) -> str:
        """How the server's thread is scheduled ("SCHED_FIFO priority 1", or "normal (…)"
        where real-time scheduling is not permitted): worth printing beside the URL."""
        return self._server.scheduling

    @property
    def trail_ticks(self) -> int:
        """How many of the latest published ticks the trail shows."""
        return self._history.maxlen or 0

    def start(self) -> None:
        """Start the server thread (lowering the GIL's switch interval to GIL_SWITCH_S while
        it serves); returns once it listens (ViewServerError if it cannot)."""
        previous = sys.getswitchinterval()
        if previous > GIL_SWITCH_S:
            sys.setswitchinterval(GIL_SWITCH_S)
            self._switch_interval = previous
        try:
            self._server.start()
        except BaseException:
            self._restore_switch_interval()
            raise

    def on_stop(self, callback: Callable[[], object]) -> None:
        """Call `callback()` (from the server's thread) when the operator presses Stop."""
        self._on_stop = callback

    def publish(self, t: float, signals: dict[str, np.ndarray], status: dict) -> None:
        """Keep one tick's values: `signals` as the session reads them (the agents' layouts),
        `status` with late_ticks, ticks, fault_code, fault_message, devices. Copies, never
        blocks: safe to call every tick from the control loop."""
        devices = status.get("devices")
        self._history.append(_Tick(
            t, {name: np.array(v, dtype=float) for name, v in signals.items()},
            {**status, "devices": self._devices if devices is None else dict(devices)}))

    def publish_snapshot(self, snapshot: Snapshot) -> None:
        """Keep a ready snapshot (a replay fills these from ticks.csv)."""
        self._history.append(snapshot)

    def finish(self, ended: str) -> None:
        """The session ended: the page says `ended` (and keeps serving the last tick)."""
        self._ended = str(ended)

    def close(self) -> None:
        """Stop serving and restore the GIL's switch interval (idempotent)."""
        self._server.close()
        self._restore_switch_interval()

    def _restore_switch_interval(self) -> None:
        """Put back the switch interval `start` lowered, if it did."""
        if self._switch_interval is not None:
            sys.setswitchinterval(self._switch_interval)
            self._switch_interval = None

    # --- the page's side (the Feed, called in the server's thread) ------------------------

    def frame(self) -> Frame | None:
        """The latest tick as a snapshot, with the trail; the same object until a new tick."""
        items = tuple(self._history)  # one C-level copy: an append cannot interleave
        if not items:
            return None
        latest, cached = items[-1], self._cache
        if cached is not None and cached[0] is latest:
            return cached[1]
        frame = Frame(self._snapshot(latest), np.array([i.q for i in items]))
        self._cache = (latest, frame)
        return frame

    def _snapshot(self, item: _Tick | Snapshot) -> Snapshot:
        """A published item as a snapshot."""
        if isinstance(item, Snapshot):
            return item
        return snapshot_from_signals(item.time_s, item.signals, self._legs,
                                     Status.from_dict(item.status))

    def state_text(self) -> tuple[str, bool]:
        """The session's state line and whether Stop is over (see page.Feed)."""
        if self._ended is not None:
            return self._ended, True
        if self._stop_error is not None:
            return self._stop_error, False
        if self._stop_requested:
            return STOPPING, True
        return "", False

    def page_opened(self) -> None:
        """A browser page opened: `page_seen` is set (a replay starts then)."""
        self.page_seen.set()

    def request_stop(self) -> None:
        """Stop pressed: call the session's callback once (again only after it failed)."""
        if self._stop_requested or self._ended is not None:
            return
        callback = self._on_stop
        if callback is None:
            self._stop_error = ("Stop pressed, but this session registered no stop: stop it "
                                "from its terminal (Ctrl-C)")
            return
        self._stop_requested, self._stop_error = True, None
        try:
            callback()
        except Exception as err:  # said on the page; the session goes on until stopped
            log.exception("live view: the stop callback failed")
            self._stop_requested = False
            self._stop_error = (f"Stop failed ({type(err).__name__}: {err}): stop the session "
                                "from its terminal (Ctrl-C)")
