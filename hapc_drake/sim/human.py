"""Human: the simulated patient's voluntary joint torque — inverse-dynamics feed-forward of
their own intended trajectory plus a compliant PD towards it, capped by their strength."""

import numpy as np
from pydrake.systems.framework import LeafSystem

from hapc_drake.config.scenario import Behaviour, HumanConfig
from hapc_drake.packed import VectorLayout
from hapc_drake.ports import N_JOINTS
from hapc_drake.sim.human_behaviour import CycleSchedule, IntentTable, voluntary_torque

# The `state` output: where the simulated patient is in their own gait.
HUMAN_STATE = VectorLayout("human state", phase=1, cycle=1, behaviour=1)
PHASE, CYCLE, BEHAVIOUR = (HUMAN_STATE.index(p) for p in ("phase", "cycle", "behaviour"))


class Human(LeafSystem):
    """Inputs joint.position/velocity; state outputs `torque` (N·m, held for a tick, like a
    neural command) and `state` (layout HUMAN_STATE: gait phase φ in [0, 1), cycle index,
    behaviour index).

    The human keeps their own cadence from `schedule`; path control imposes no timing.
    """

    def __init__(self, human: HumanConfig, tables: list[IntentTable],
                 schedule: CycleSchedule, period_s: float):
        super().__init__()
        self._tables, self._schedule, self._dt = tables, schedule, period_s
        self._behaviours: list[Behaviour] = human.behaviours
        self._kp = np.tile(human.kp_nm_per_rad, 2)
        self._kd = np.tile(human.kd_nm_s_per_rad, 2)
        self._strength = np.tile(human.strength_nm, 2)
        self._q = self.DeclareVectorInputPort("joint.position", N_JOINTS)
        self._v = self.DeclareVectorInputPort("joint.velocity", N_JOINTS)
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
        state = discrete_state.get_mutable_value(self._state)
        torque = discrete_state.get_mutable_value(self._torque)
        phase, cycle = state[PHASE], int(state[CYCLE])
        sched = self._schedule
        b = int(sched.behaviour[cycle])
        behaviour = self._behaviours[b]
        voluntary_torque(self._tables[b].packed, phase, sched.amplitude[cycle],
                         1.0 / sched.period[cycle], behaviour.feedforward_scale,
                         behaviour.stiffness_scale, self._kp, self._kd, self._strength,
                         self._q.Eval(context), self._v.Eval(context), torque)
        phase += self._dt / sched.period[cycle]
        if phase >= 1.0:
            phase -= 1.0
            cycle = min(cycle + 1, len(sched.period) - 1)
        state[PHASE], state[CYCLE], state[BEHAVIOUR] = phase, cycle, sched.behaviour[cycle]
