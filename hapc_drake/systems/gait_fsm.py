"""GaitFSM: stance/swing per leg from the path progress and the cycle count (ILC trigger)."""

import numpy as np
from pydrake.systems.framework import LeafSystem

from hapc_drake.laws.gait_phase import gait_step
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
        # discrete_state starts as a copy of the current state: update it in place.
        gait_step(self._tracking.Eval(context)[L.PROGRESS], self._stance,
                  discrete_state.get_mutable_vector(self._gait).get_mutable_value(),
                  discrete_state.get_mutable_vector(self._memory).get_mutable_value())
