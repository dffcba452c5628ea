"""Human: the simulated patient's voluntary joint torque — inverse-dynamics feed-forward of
their own intended trajectory plus a compliant PD towards it, capped by their strength."""

from dataclasses import dataclass

import numpy as np
from pydrake.systems.framework import LeafSystem

from hapc_drake.config.scenario import Behaviour, HumanConfig
from hapc_drake.config.subject import Subject
from hapc_drake.laws.jit import jit
from hapc_drake.packed import VectorLayout
from hapc_drake.ports import N_JOINTS
from hapc_drake.sim.human_behaviour import CycleSchedule, IntentTable, voluntary_torque


@dataclass(frozen=True)
class Feedback:
    """The human's feedback gains (N·m/rad, N·m·s/rad), torque cap (N·m), [hip, knee], and
    how many ticks old the joint state it acts on is (1: the tick's hold only)."""

    kp: np.ndarray
    kd: np.ndarray
    strength: np.ndarray
    delay_ticks: int

    @classmethod
    def suspended(cls, human: HumanConfig) -> "Feedback":
        """The scenario's gains for the leg in the air, on the last tick's state."""
        return cls(np.asarray(human.kp_nm_per_rad), np.asarray(human.kd_nm_s_per_rad),
                   np.asarray(human.strength_nm), 1)

    @classmethod
    def walking(cls, subject: Subject, period_s: float) -> "Feedback":
        """The subject's reflex: gains and strength per kg times their mass, its delay in
        ticks (the tick's hold counts as one)."""
        r, m = subject.reflex, subject.mass_kg
        return cls(m * np.asarray(r.kp_nm_per_rad_kg), m * np.asarray(r.kd_nm_s_per_rad_kg),
                   m * np.asarray(r.strength_nm_per_kg), max(1, round(r.delay_s / period_s)))


# The `state` output: where the simulated patient is in their own gait.
HUMAN_STATE = VectorLayout("human state", phase=1, cycle=1, behaviour=1)
PHASE, CYCLE, BEHAVIOUR = (HUMAN_STATE.index(p) for p in ("phase", "cycle", "behaviour"))


class Human(LeafSystem):
    """Input joint.state ([q (rad), q̇ (rad/s)]); state outputs `torque` (N·m, held for a
    tick, like a neural command) and `state` (layout HUMAN_STATE: gait phase φ in [0, 1),
    cycle index, behaviour index).

    The human keeps their own cadence from `schedule`; path control imposes no timing.
    """

    def __init__(self, human: HumanConfig, tables: list[IntentTable],
                 schedule: CycleSchedule, period_s: float, feedback: Feedback):
        super().__init__()
        self._tables, self._schedule, self._dt = tables, schedule, period_s
        self._behaviours: list[Behaviour] = human.behaviours
        # What the compiled tick reads: every behaviour's table stacked, and its scales.
        self._packed = np.ascontiguousarray(np.stack([t.packed for t in tables]))
        self._scales = np.array([[b.feedforward_scale, b.stiffness_scale]
                                 for b in human.behaviours])
        self._kp, self._kd, self._strength = (np.tile(v, 2) for v in (
            feedback.kp, feedback.kd, feedback.strength))
        self._x = self.DeclareVectorInputPort("joint.state", 2 * N_JOINTS)
        # the joint states the feedback has not seen yet, newest first (+ a 'filled' flag)
        self._history = self.DeclareDiscreteState(np.zeros(
            feedback.delay_ticks * 2 * N_JOINTS + 1))
        self._torque = self.DeclareDiscreteState(np.zeros(N_JOINTS))
        self._state = self.DeclareDiscreteState(HUMAN_STATE.pack())
        self.DeclareStateOutputPort("torque", self._torque)
        self.DeclareStateOutputPort("state", self._state)
        self.DeclarePeriodicDiscreteUpdateEvent(period_s, 0.0, self._update)

    @property
    def schedule(self) -> CycleSchedule:
        """The seeded cycle periods, amplitudes and behaviours this human follows."""
        return self._schedule

    def intention(self, phase: float, cycle: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Intended q (rad), q̇ (rad/s) and feed-forward torque (N·m) at phase φ of `cycle`."""
        sched = self._schedule
        b = int(sched.behaviour[cycle])
        omega = 1.0 / sched.period[cycle]
        _, dq, _, G, H, _, _ = self._tables[b].sample(phase)
        ff = self._behaviours[b].feedforward_scale * (G + omega * omega * H)
        return self.intended_q(np.array([phase]), np.array([cycle]))[0], dq * omega, ff

    def intended_q(self, phase: np.ndarray, cycle: np.ndarray) -> np.ndarray:
        """Intended q (rad, a row per entry) at each phase φ of its cycle: the behaviour's
        table, its deviation scaled by the cycle's amplitude."""
        sched = self._schedule
        behaviour = sched.behaviour[cycle]
        q = np.empty((len(phase), N_JOINTS))
        for b, table in enumerate(self._tables):
            rows = behaviour == b
            table_q, _, dev, *_ = table.sample(phase[rows])
            q[rows] = table_q + (sched.amplitude[cycle[rows]] - 1.0)[:, None] * dev
        return q

    def _update(self, context, discrete_state) -> None:
        # discrete_state starts as a copy of the current state: update it in place.
        sched = self._schedule
        human_tick(self._packed, self._scales, sched.behaviour, sched.amplitude, sched.period,
                   self._kp, self._kd, self._strength, self._dt, self._x.Eval(context),
                   discrete_state.get_mutable_value(self._history),
                   discrete_state.get_mutable_value(self._state),
                   discrete_state.get_mutable_value(self._torque))


@jit
def delayed(x, history) -> np.ndarray:
    """Push the joint state x into `history` (the last entry flags it filled; before, every
    slot takes x) and return the oldest: x as it was len(history) // len(x) − 1 ticks ago."""
    m = x.shape[0]
    slots = (history.shape[0] - 1) // m
    if history[-1] < 0.5:
        for k in range(slots):
            history[k * m:(k + 1) * m] = x
        history[-1] = 1.0
    for k in range(slots - 1, 0, -1):
        history[k * m:(k + 1) * m] = history[(k - 1) * m:k * m]
    history[:m] = x
    return history[(slots - 1) * m:slots * m]


@jit
def human_tick(packed, scales, behaviour, amplitude, period, kp, kd, strength, dt, x, history,
               state, torque) -> None:
    """One tick of the human in place: the voluntary torque at the current phase of the
    current cycle (its behaviour's table `packed[b]`, `scales[b]` = feed-forward and stiffness
    scale) with the feedback on the delayed joint state, then the phase advanced by dt at this
    cycle's cadence (the cycle index moves on at the wrap, staying on the last cycle of the
    schedule). x = [q, q̇] of the joints."""
    n = torque.shape[0]
    phase, cycle = state[PHASE], int(state[CYCLE])
    b = int(behaviour[cycle])
    seen = delayed(x, history)
    voluntary_torque(packed[b], phase, amplitude[cycle], 1.0 / period[cycle], scales[b, 0],
                     scales[b, 1], kp, kd, strength, seen[:n], seen[n:], torque)
    phase += dt / period[cycle]
    if phase >= 1.0:
        phase -= 1.0
        cycle = min(cycle + 1, period.shape[0] - 1)
    state[PHASE], state[CYCLE], state[BEHAVIOUR] = phase, cycle, behaviour[cycle]
