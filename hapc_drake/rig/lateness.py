"""The rig's lateness policy: a late tick rides through while every device stays inside its own
budget; the session goes to the safe state before a tick that would exceed one, or when too many
ticks are late within a window. Plain Python, no Drake.

The budgets are the devices' own rules (protocols.md), applied to our side of each link:
- the Exo-H3 link: Technaid's driver calls the link lost when nothing arrives for 30 ms (a cycle's
  last frame more than 20 ms late). No torque set-point may follow the one before it by more than
  `exo.stale_after_s` (30 ms by default); at 100 Hz that is a tick at most 20 ms late.
- the RehaMove3: a late low-level pulse is a pulse not given (less stimulation, never more), but
  an answer read later than the client's acknowledgement timeout (200 ms) can no longer be told
  from a lost one, so no tick may follow the one before it by more than that.
- the data a command is computed from: the exo reading behind a torque or a pulse may be at most
  `exo.stale_after_s` old when the command goes out (checked by the drivers, which refuse to send
  otherwise; their worst is reported here).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

from hapc_drake.config.scenario import RigConfig
from hapc_drake.rig.devices.rehamove3 import ACK_TIMEOUT_S
from hapc_drake.rig.runner import TickStart


@dataclass(frozen=True)
class Budgets:
    """The limits a session rides through lateness within (s, and a count per window)."""

    exo_link_s: float
    stimulator_ack_s: float
    data_age_s: float
    late_ticks_allowed: int
    window_s: float


def budgets_for(rig: RigConfig, stimulator_ack_s: float = ACK_TIMEOUT_S) -> Budgets:
    """The budgets of a scenario's `rig` block and a stimulator client's acknowledgement
    timeout."""
    return Budgets(exo_link_s=rig.exo.stale_after_s, stimulator_ack_s=stimulator_ack_s,
                   data_age_s=rig.exo.stale_after_s, late_ticks_allowed=rig.late_ticks_allowed,
                   window_s=rig.late_window_s)


@dataclass
class _Worst:
    """The worst value seen against one budget (s)."""

    limit_s: float
    worst_s: float = 0.0

    def report(self) -> dict:
        """Limit, worst and the margin left (ms), JSON-ready."""
        return {"limit_ms": round(1e3 * self.limit_s, 3), "worst_ms": round(1e3 * self.worst_s, 3),
                "margin_ms": round(1e3 * (self.limit_s - self.worst_s), 3)}


class LatenessPolicy:
    """Judges each tick before it runs (`admit`) and keeps how close each budget came."""

    def __init__(self, budgets: Budgets):
        self.budgets = budgets
        self.exo_link = _Worst(budgets.exo_link_s)
        self.stimulator_ack = _Worst(budgets.stimulator_ack_s)
        self.data_age = _Worst(budgets.data_age_s)
        self._late_at: deque[float] = deque()
        self.most_late_in_window = 0
        self.refusal: str | None = None

    def admit(self, tick: TickStart) -> str | None:
        """Why `tick` must not run (a budget it would exceed), or None to run it."""
        b = self.budgets
        gap = tick.gap_s if math.isfinite(tick.gap_s) else 0.0
        for worst in (self.exo_link, self.stimulator_ack):
            worst.worst_s = max(worst.worst_s, gap)
        if gap > b.exo_link_s:
            return self._refuse(f"tick {1e3 * gap:.1f} ms after the one before (the Exo-H3 "
                                f"link allows {1e3 * b.exo_link_s:.0f} ms)")
        if gap > b.stimulator_ack_s:
            return self._refuse(f"tick {1e3 * gap:.1f} ms after the one before (the RehaMove3's "
                                f"answers time out after {1e3 * b.stimulator_ack_s:.0f} ms)")
        if tick.late:
            self._late_at.append(tick.start_s)
        while self._late_at and self._late_at[0] <= tick.start_s - b.window_s:
            self._late_at.popleft()
        self.most_late_in_window = max(self.most_late_in_window, len(self._late_at))
        if len(self._late_at) > b.late_ticks_allowed:
            return self._refuse(f"{len(self._late_at)} late ticks within {b.window_s:g} s "
                                f"(rig.late_ticks_allowed: {b.late_ticks_allowed})")
        return None

    def _refuse(self, why: str) -> str:
        self.refusal = why
        return why

    def report(self, worst_data_age_s: float) -> dict:
        """How close each budget came (`worst_data_age_s`: the oldest exo data a driver sent a
        command from, which the drivers check), and the window's count, JSON-ready."""
        self.data_age.worst_s = max(self.data_age.worst_s, worst_data_age_s)
        return {"exo_link": self.exo_link.report(),
                "stimulator_ack": self.stimulator_ack.report(),
                "data_age": self.data_age.report(),
                "late_window": {"late_ticks_allowed": self.budgets.late_ticks_allowed,
                                "window_s": self.budgets.window_s,
                                "most_late_in_window": self.most_late_in_window},
                "refused": self.refusal}
