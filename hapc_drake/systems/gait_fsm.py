"""GaitFSM: stance/swing per leg from the path progress and the cycle count (ILC trigger)."""

import numpy as np
from pydrake.systems.framework import LeafSystem

from hapc_drake.laws.gait_phase import detect_wrap, leg_phase
from hapc_drake.systems import layout as L


class GaitFSM(LeafSystem):
    """Input `tracking`; state output `gait` = [phase_r, phase_l, cycle_r, cycle_l]
    (phase 0 stance, 1 swing). A cycle ends when s wraps from the end of the path to its
    start (with hysteresis)."""

    def __init__(self, stance_fraction: float, period_s: float):
        super().__init__()
        self._stance = stance_fraction
        self._tracking = self.DeclareVectorInputPort("tracking", L.TRACKING_SIZE)
        self._gait = self.DeclareDiscreteState(np.zeros(L.GAIT_SIZE))
        # [s_prev (2), armed (2)]; s_prev < 0 means no sample yet.
        self._memory = self.DeclareDiscreteState(np.array([-1.0, -1.0, 1.0, 1.0]))
        self.DeclareStateOutputPort("gait", self._gait)
        self.DeclarePeriodicDiscreteUpdateEvent(period_s, 0.0, self._update)

    def _update(self, context, discrete_state) -> None:
        s = self._tracking.Eval(context)[L.PROGRESS]
        gait = context.get_discrete_state(self._gait).get_value()
        memory = context.get_discrete_state(self._memory).get_value()
        new_gait, new_memory = np.empty(4), np.empty(4)
        for leg in range(L.N_LEGS):
            s_leg = float(s[leg])
            s_prev = s_leg if memory[leg] < 0 else float(memory[leg])
            wrapped, armed = detect_wrap(s_prev, s_leg, memory[2 + leg] > 0.5)
            new_gait[leg] = leg_phase(s_leg, self._stance)
            new_gait[2 + leg] = gait[2 + leg] + wrapped
            new_memory[leg], new_memory[2 + leg] = s_leg, armed
        discrete_state.get_mutable_vector(self._gait).SetFromVector(new_gait)
        discrete_state.get_mutable_vector(self._memory).SetFromVector(new_memory)
