"""Human: the simulated patient's voluntary joint torque — inverse-dynamics feed-forward of
their own intended trajectory plus a compliant PD towards it, capped by their strength."""

import numpy as np
from pydrake.systems.framework import LeafSystem

from hapc_drake.config.scenario import Behaviour, HumanConfig
from hapc_drake.laws.jit import jit
from hapc_drake.packed import VectorLayout
from hapc_drake.ports import N_JOINTS
from hapc_drake.sim.human_behaviour import CycleSchedule, IntentTable, voluntary_torque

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
                 schedule: CycleSchedule, period_s: float):
        super().__init__()
        self._tables, self._schedule, self._dt = tables, schedule, period_s
        self._behaviours: list[Behaviour] = human.behaviours
        # What the compiled tick reads: every behaviour's table stacked, and its scales.
        self._packed = np.ascontiguousarray(np.stack([t.packed for t in tables]))
        self._scales = np.array([[b.feedforward_scale, b.stiffness_scale]
                                 for b in human.behaviours])
        self._kp = np.tile(human.kp_nm_per_rad, 2)
        self._kd = np.tile(human.kd_nm_s_per_rad, 2)
        self._strength = np.tile(human.strength_nm, 2)
        self._x = self.DeclareVectorInputPort("joint.state", 2 * N_JOINTS)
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
        q, dq, dev, G, H = self._tables[b].sample(phase)
        q = q + (sched.amplitude[cycle] - 1.0) * dev
        ff = self._behaviours[b].feedforward_scale * (G + omega * omega * H)
        return q, dq * omega, ff

    def _update(self, context, discrete_state) -> None:
        # discrete_state starts as a copy of the current state: update it in place.
        sched = self._schedule
        human_tick(self._packed, self._scales, sched.behaviour, sched.amplitude, sched.period,
                   self._kp, self._kd, self._strength, self._dt, self._x.Eval(context),
                   discrete_state.get_mutable_value(self._state),
                   discrete_state.get_mutable_value(self._torque))


@jit
def human_tick(packed, scales, behaviour, amplitude, period, kp, kd, strength, dt, x, state,
               torque) -> None:
    """One tick of the human in place: the voluntary torque at the current phase of the
    current cycle (its behaviour's table `packed[b]`, `scales[b]` = feed-forward and stiffness
    scale), then the phase advanced by dt at this cycle's cadence (the cycle index moves on at
    the wrap, staying on the last cycle of the schedule). x = [q, q̇] of the joints."""
    n = torque.shape[0]
    phase, cycle = state[PHASE], int(state[CYCLE])
    b = int(behaviour[cycle])
    voluntary_torque(packed[b], phase, amplitude[cycle], 1.0 / period[cycle], scales[b, 0],
                     scales[b, 1], kp, kd, strength, x[:n], x[n:], torque)
    phase += dt / period[cycle]
    if phase >= 1.0:
        phase -= 1.0
        cycle = min(cycle + 1, period.shape[0] - 1)
    state[PHASE], state[CYCLE], state[BEHAVIOUR] = phase, cycle, behaviour[cycle]
