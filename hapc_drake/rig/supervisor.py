"""The rig's safety supervisor: one object both drivers and the runner report to. On the first
fault it latches, and puts the devices into their safe state at once (no further pulses,
Ll_stop written, the exoskeleton motor-stopped) — not at the next tick, not at shutdown.

An electrode error is the one fault that does not stop the session: that channel alone stops
for good and the fault is reported. Plain Python, no Drake."""

from __future__ import annotations

import contextlib
import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np

from hapc_drake.ports import StationFault
from hapc_drake.rig.safety import ELECTRODE_ERROR, NO_FAULT, STALE_EXO, Watchdog

SafeAction = tuple[str, Callable[[], object]]  # (name, action that makes one device safe)


@dataclass(frozen=True)
class FaultRecord:
    """A fault as the session reports it: what, when (session s), and how long the safe state
    took to reach (wall s from detection until every safe action had been issued)."""

    code: str
    message: str
    time_s: float
    channel: int | None
    to_safe_state_s: float
    actions: tuple[str, ...]
    detected_at_s: float = math.nan  # the supervisor's clock when it was detected


class RigSupervisor:
    """Latching fault handling for one session (see module docstring)."""

    def __init__(self, n_channels: int, *, stale_after_s: float,
                 clock: Callable[[], float] = time.monotonic,
                 on_fault: Callable[[StationFault], None] | None = None):
        """`on_fault` hears each latched fault the moment it latches (the operator's terminal
        and live view), after the devices were made safe."""
        self.watchdog = Watchdog(stale_after_s)
        self.on_fault = on_fault
        self.worst_data_age_s = 0.0  # the oldest exo data a command was sent from (s)
        self.channel_enabled = np.ones(n_channels, dtype=bool)
        self.records: list[FaultRecord] = []
        self._clock = clock
        self._safe_actions: list[SafeAction] = []
        self._latest_electrode: StationFault | None = None

    def add_safe_action(self, name: str, action: Callable[[], object]) -> None:
        """Register what makes a device safe (run once, at the first latched fault)."""
        self._safe_actions.append((name, action))

    @property
    def tripped(self) -> bool:
        """A fault is latched: the devices are (being) put in their safe state."""
        return self.watchdog.tripped

    @property
    def fault(self) -> StationFault:
        """What station.fault publishes: the latched fault, else the latest electrode error."""
        if self.watchdog.tripped:
            return self.watchdog.fault
        return self._latest_electrode or NO_FAULT

    def trip(self, code: str, message: str, time_s: float, channel: int | None = None) -> None:
        """Latch a fault found by a driver (first one wins) and reach the safe state now."""
        if not self.watchdog.tripped:
            self._enter_safe_state(self.watchdog.trip(code, message, time_s, channel))

    def check(self, time_s: float, exo_age_s: float | None,
              signals: Mapping[str, np.ndarray]) -> None:
        """The per-tick watchdog: stale exo data, non-finite signals.

        `exo_age_s` is the age of the latest complete exo reading (None: none yet)."""
        if self.watchdog.tripped:
            return
        last = None if exo_age_s is None else time_s - exo_age_s
        fault = self.watchdog.check(time_s, last, None, signals)
        if fault is not None:
            self._enter_safe_state(fault)

    def fresh_enough(self, data_age_s: float | None, what: str, time_s: float) -> bool:
        """Whether a command computed from exo data `data_age_s` old (None: no reading) may go
        out now; if not, latch `stale_exo` (the command is not sent)."""
        limit = self.watchdog.stale_after_s
        if data_age_s is not None and math.isfinite(data_age_s) and data_age_s <= limit:
            self.worst_data_age_s = max(self.worst_data_age_s, data_age_s)
            return True
        age = "no exo reading" if data_age_s is None else f"exo data {1e3 * data_age_s:.1f} ms old"
        self.trip(STALE_EXO, f"{what} not sent: computed from {age} (limit "
                  f"{1e3 * limit:.0f} ms)", time_s)
        return False

    def electrode_error(self, channel: int, time_s: float, detail: str = "") -> None:
        """Stop one channel for good (the others go on) and report it."""
        if not self.channel_enabled[channel]:
            return
        started = self._clock()
        self.channel_enabled[channel] = False
        fault = StationFault(ELECTRODE_ERROR, f"electrode error on channel {channel}"
                             + (f": {detail}" if detail else ""), time_s, channel)
        self._latest_electrode = fault
        self.records.append(FaultRecord(fault.code, fault.message, time_s, channel,
                                        self._clock() - started, (f"channel {channel} off",),
                                        started))

    def request_stop(self, reason: str, time_s: float) -> None:
        """The operator's stop (Ctrl-C, SIGTERM, end of the session's duration is not one)."""
        self.trip("operator_stop", reason, time_s)

    def _enter_safe_state(self, fault: StationFault) -> None:
        started = self._clock()
        done = []
        for name, action in self._safe_actions:
            try:
                action()
                done.append(name)
            except Exception as err:  # every action runs, whatever the one before did
                done.append(f"{name} failed: {err}")
        elapsed = self._clock() - started
        self.records.append(FaultRecord(fault.code, fault.message, fault.time_s, fault.channel,
                                        elapsed, tuple(done), started))
        if self.on_fault is not None:
            with contextlib.suppress(Exception):  # telling the operator never undoes the safety
                self.on_fault(fault)

    def report(self) -> list[dict]:
        """The fault records as JSON-ready dicts (times in s, the safe-state time in ms)."""
        return [{"code": r.code, "message": r.message,
                 "time_s": None if math.isnan(r.time_s) else round(r.time_s, 4),
                 "channel": r.channel, "to_safe_state_ms": round(1e3 * r.to_safe_state_s, 3),
                 "actions": list(r.actions)} for r in self.records]
