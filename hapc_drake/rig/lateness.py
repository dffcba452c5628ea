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

Each late tick is also given a cause (`late_cause`) from where the loop's time went since the
tick before (`tick_probe`).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

from hapc_drake.config.scenario import RigConfig
from hapc_drake.rig.devices.rehamove3 import ACK_TIMEOUT_S
from hapc_drake.rig.runner import TickStart
from hapc_drake.rig.tick_probe import UNKNOWN, TickShare

LATE_CAUSES = {
    "paging": "the loop waited for its memory, paged out, to be read back (major page faults)",
    "vm": "the hypervisor gave the loop's CPU to another machine (steal)",
    "machine": "other processes had the loop's CPU (it waited on the run queue)",
    "threads": "the session's other threads ran (emulated devices, live view; the interpreter "
               "is theirs while they do)",
    "step": "the tick's own work overran",
    "unexplained": "none of these covers half of it (waiting on I/O or a lock)",
}
"""Why a tick was late: paging if the loop had a major page fault since the tick before, else the
biggest share of that time that covers at least half of its lateness (`late_cause`)."""


def late_cause(tick: TickStart, share: TickShare, period_s: float) -> str | None:
    """The cause of `tick`'s lateness (a key of LATE_CAUSES), None if it is not late. The
    lateness is how much the time since the tick before exceeds the period (the wake-up's
    lateness for the first tick); a share is a candidate if it covers half of that. A major
    page fault (a wait for the disk, which no share shows) makes it `paging`."""
    if not tick.late:
        return None
    if share.major_faults > 0:
        return "paging"
    over = tick.gap_s - period_s if tick.gap_s > 0.0 and math.isfinite(period_s) else 0.0
    excess = max(tick.late_s, over)
    shares = {"vm": share.steal_s, "machine": share.runqueue_s, "threads": share.threads_s,
              "step": share.own_cpu_s}
    covering = {k: v for k, v in shares.items() if v >= excess / 2.0}  # NaN never covers
    return max(covering, key=covering.get) if covering else "unexplained"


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
        self.causes = dict.fromkeys(LATE_CAUSES, 0)  # late ticks that ran, by cause
        self.cause: str | None = None  # the last judged tick's

    def admit(self, tick: TickStart, share: TickShare = UNKNOWN,
              period_s: float = math.nan) -> str | None:
        """Why `tick` must not run (a budget it would exceed, and what made it late), or None
        to run it. `share` is where the loop's time went since the tick before (`period_s`
        the tick period), which gives the late tick its cause."""
        b = self.budgets
        gap = tick.gap_s if math.isfinite(tick.gap_s) else 0.0
        self.cause = late_cause(tick, share, period_s)
        because = f"; cause: {self.cause}{_shares_text(share)}" if self.cause else ""
        for worst in (self.exo_link, self.stimulator_ack):
            worst.worst_s = max(worst.worst_s, gap)
        if gap > b.exo_link_s:
            return self._refuse(f"tick {1e3 * gap:.1f} ms after the one before (the Exo-H3 "
                                f"link allows {1e3 * b.exo_link_s:.0f} ms){because}")
        if gap > b.stimulator_ack_s:
            return self._refuse(f"tick {1e3 * gap:.1f} ms after the one before (the RehaMove3's "
                                f"answers time out after {1e3 * b.stimulator_ack_s:.0f} ms)"
                                f"{because}")
        if tick.late:
            self._late_at.append(tick.start_s)
        while self._late_at and self._late_at[0] <= tick.start_s - b.window_s:
            self._late_at.popleft()
        self.most_late_in_window = max(self.most_late_in_window, len(self._late_at))
        if len(self._late_at) > b.late_ticks_allowed:
            return self._refuse(f"{len(self._late_at)} late ticks within {b.window_s:g} s "
                                f"(rig.late_ticks_allowed: {b.late_ticks_allowed}){because}")
        if self.cause is not None:
            self.causes[self.cause] += 1
        return None

    def _refuse(self, why: str) -> str:
        """Keep the refusal (the first stops the session) and return it."""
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
                "late_causes": dict(self.causes),
                "refused": self.refusal}


def _shares_text(share: TickShare) -> str:
    """", steal … ms, run queue … ms, …" for a refusal's message (unknown shares left out)."""
    parts = (("steal", share.steal_s), ("run queue", share.runqueue_s),
             ("other threads", share.threads_s), ("own CPU", share.own_cpu_s))
    faults = f", major page faults {share.major_faults:.0f}" if share.major_faults > 0 else ""
    return "".join(f", {name} {1e3 * v:.1f} ms" for name, v in parts if math.isfinite(v)) + faults
