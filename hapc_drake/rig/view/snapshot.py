"""What one update of the live view shows: a `Snapshot` of the session at one tick, in SI
units, filled the same way from a live tick's signals and from a recorded ticks.csv row (both
go through the per-tick table `Ticks`), so the page cannot tell a session from its replay."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from hapc_drake.config.subject import channel_side
from hapc_drake.ports import LEGS, N_JOINTS, joint_phase_index
from hapc_drake.results.tables import ticks_from_signals
from hapc_drake.results.ticks import Ticks

NO_FAULT = "none"  # the station's fault code when healthy (hapc_drake.ports.StationFault)


@dataclass(frozen=True)
class Status:
    """The session's own state at a tick (the `status` dict of `LiveView.publish`)."""

    late_ticks: int = 0
    ticks: int = 0
    fault_code: str = NO_FAULT
    fault_message: str = ""
    devices: dict[str, str] = field(default_factory=dict)

    @classmethod
    def from_dict(cls, status: dict) -> Status:
        """From the session's dict; a missing key keeps its default (nothing to report)."""
        return cls(late_ticks=int(status.get("late_ticks", 0)),
                   ticks=int(status.get("ticks", 0)),
                   fault_code=str(status.get("fault_code", NO_FAULT) or NO_FAULT),
                   fault_message=str(status.get("fault_message", "")),
                   devices={str(k): str(v) for k, v in (status.get("devices") or {}).items()})


@dataclass(frozen=True)
class Snapshot:
    """The session at one tick. Angles in rad (degrees only on the page); joints in the order
    of hapc_drake.ports.JOINT_NAMES, muscles in the scenario's channel order; K and γ are
    those of each joint's (muscle's) leg's current phase. NaN where the source lacks a value
    (a replayed folder without that column)."""

    time_s: float
    q: np.ndarray  # joint angles the controller saw (rad, 4)
    q_ref: np.ndarray  # reference point on the path (rad, 4)
    err: np.ndarray  # path error ε = q_ref − q (rad, 4)
    exo_torque: np.ndarray  # commanded (N·m, 4)
    stiffness: np.ndarray  # K of the current phase (N·m/rad, 4)
    pulse_width: np.ndarray  # commanded (µs, k)
    gamma: np.ndarray  # γ of the current phase (k)
    fitness: np.ndarray  # estimated μ (k)
    r_fesb: float  # FES band radius (rad)
    cycles: np.ndarray  # completed cycles per leg (2)
    status: Status

    @property
    def faulted(self) -> bool:
        """Whether a fault has latched."""
        return self.status.fault_code != NO_FAULT


@dataclass(frozen=True)
class Frame:
    """What a page draws at one update: the latest snapshot and the recent joint angles."""

    snapshot: Snapshot
    trail: np.ndarray  # q of the last ticks, oldest first (rad, ticks × 4)


def _phase_entries(phase: np.ndarray) -> np.ndarray | None:
    """The per-(phase, joint) index of each joint's current phase; None if a phase is unknown."""
    if not np.all(np.isfinite(phase)):
        return None
    return joint_phase_index(phase)


def current_stiffness(stiffness: np.ndarray, phase: np.ndarray) -> np.ndarray:
    """Each joint's K in its leg's current phase, from the per-(phase, joint) row."""
    entries = _phase_entries(phase)
    return np.full(N_JOINTS, np.nan) if entries is None else stiffness[entries]


def current_gamma(gamma: np.ndarray, phase: np.ndarray, channel_legs: np.ndarray) -> np.ndarray:
    """Each muscle's γ in its leg's current phase, from the (phase × channel) row."""
    if not np.all(np.isfinite(phase)):
        return np.full(len(channel_legs), np.nan)
    return gamma[phase[channel_legs].astype(int), np.arange(len(channel_legs))]


def channel_legs(channels: list[str]) -> np.ndarray:
    """The leg index (hapc_drake.ports.LEGS) of each channel, from its _r / _l suffix."""
    return np.array([LEGS.index(channel_side(c)) for c in channels], dtype=int)


def snapshot_from_ticks(ticks: Ticks, row: int, legs_of_channels: np.ndarray,
                        status: Status) -> Snapshot:
    """Row `row` of a per-tick table as a snapshot (copies: the table may be reused)."""
    phase = ticks.phase[row]
    return Snapshot(
        time_s=float(ticks.time[row]), q=ticks.q[row].copy(), q_ref=ticks.q_ref[row].copy(),
        err=ticks.err[row].copy(), exo_torque=ticks.exo_torque[row].copy(),
        stiffness=current_stiffness(ticks.stiffness[row], phase),
        pulse_width=ticks.pulse_width[row].copy(),
        gamma=current_gamma(ticks.gamma[row], phase, legs_of_channels),
        fitness=ticks.fitness[row].copy(), r_fesb=float(ticks.r_fesb[row]),
        cycles=ticks.cycle[row].copy(), status=status)


def snapshot_from_signals(time_s: float, signals: dict[str, np.ndarray],
                          legs_of_channels: np.ndarray, status: Status) -> Snapshot:
    """A live tick's signals (the rig session's, laid out by the agents' VectorLayouts) as a
    snapshot, through the same per-tick table the recorder writes ticks.csv from."""
    rows = {name: np.asarray(v, dtype=float)[None, :] for name, v in signals.items()}
    table = ticks_from_signals(np.array([time_s]), rows, len(legs_of_channels))
    return snapshot_from_ticks(table, 0, legs_of_channels, status)
