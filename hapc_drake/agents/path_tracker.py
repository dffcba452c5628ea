"""PathTracker: the reference point on the closed hip–knee path (the closest point, paper
eq. 1), the path error and the gait progress of each leg."""

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from hapc_drake.laws.path_projection import PathProjector
from hapc_drake.packed import VectorLayout
from hapc_drake.ports import N_JOINTS, N_LEGS

# The `tracking` output (and `tracking.log`, where progress < 0 means no tick yet).
TRACKING = VectorLayout(
    "tracking",
    ref=N_JOINTS,  # reference point q_ref (rad)
    err=N_JOINTS,  # path error ε = q_ref − q_act (rad)
    progress=N_LEGS,  # s per leg in [0, 1)
)


class PathTracker(LeafSystem):
    """Input joint.position (rad); output `tracking` (layout TRACKING), computed
    once per tick from the current joints; state output `tracking.log` holds the value the
    controllers used at the last tick (for logging without recomputation).

    The reference point is the closest point of the whole path. Where the path nearly meets
    itself, two branches can be about as close: a branch within `tie` (rad) of the closest
    that is continuous with the last tick's reference point (nearest in progress) keeps the
    reference, so it does not flicker between branches.
    """

    def __init__(self, path_points: np.ndarray, period_s: float, tie: float):
        super().__init__()
        self._projector = PathProjector(path_points, tie)
        self._q = self.DeclareVectorInputPort("joint.position", N_JOINTS)
        self._log = self.DeclareDiscreteState(TRACKING.pack(progress=-1.0))
        self._out = self.DeclareVectorOutputPort(
            "tracking", BasicVector(TRACKING.size), self._calc_tracking,
            {self.xd_ticket(), self.all_input_ports_ticket()},
        )
        self.DeclareStateOutputPort("tracking.log", self._log)
        self.DeclarePeriodicDiscreteUpdateEvent(period_s, 0.0, self._remember)

    def _calc_tracking(self, context, output) -> None:
        previous = context.get_discrete_state(self._log).get_value()[TRACKING.progress]
        y = output.get_mutable_value()
        self._projector.track(self._q.Eval(context), previous, y[TRACKING.ref],
                              y[TRACKING.err], y[TRACKING.progress])

    def _remember(self, context, discrete_state) -> None:
        discrete_state.get_mutable_value(self._log)[:] = self._out.Eval(context)
