"""PathTracker: the reference point on the closed hip–knee path, the path error and the gait
progress of each leg (paper eq. 1; assistance acts orthogonally to the path)."""

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from hapc_drake.laws.path_projection import PathProjector, advance_anchors
from hapc_drake.packed import VectorLayout
from hapc_drake.ports import N_JOINTS, N_LEGS

# The `tracking` output (and `tracking.log`): in `tracking.log`, `segment` is the search anchor.
TRACKING = VectorLayout(
    "tracking",
    ref=N_JOINTS,  # reference point q_ref (rad)
    err=N_JOINTS,  # path error ε = q_ref − q_act (rad)
    progress=N_LEGS,  # s per leg in [0, 1)
    segment=N_LEGS,  # segment of the reference point
)


class PathTracker(LeafSystem):
    """Input joint.position (rad); output `tracking` (layout TRACKING), computed
    once per tick from the current joints; state output `tracking.log` holds the value the
    controllers used at the last tick (for logging without recomputation).

    Each leg remembers the furthest segment it has reached (its anchor); the search covers
    `window` segments ahead of it and `back` behind, so the reference cannot jump where the
    curve nearly meets itself, and a leg far off the path cannot drag its reference point
    backwards along the path (path control imposes no timing, but progress is kept).
    """

    def __init__(self, path_points: np.ndarray, period_s: float, window: int = 8,
                 back: int = 2):
        super().__init__()
        self._projector = PathProjector(path_points, window, back)
        self._q = self.DeclareVectorInputPort("joint.position", N_JOINTS)
        # No anchor yet (segment −1): the first tick searches the whole path.
        self._log = self.DeclareDiscreteState(TRACKING.pack(segment=-1.0))
        self._out = self.DeclareVectorOutputPort(
            "tracking", BasicVector(TRACKING.size), self._calc_tracking,
            {self.xd_ticket(), self.all_input_ports_ticket()},
        )
        self.DeclareStateOutputPort("tracking.log", self._log)
        self.DeclarePeriodicDiscreteUpdateEvent(period_s, 0.0, self._remember)

    def _calc_tracking(self, context, output) -> None:
        anchors = context.get_discrete_state(self._log).get_value()[TRACKING.segment]
        y = output.get_mutable_value()
        self._projector.track(self._q.Eval(context), anchors, y[TRACKING.ref],
                              y[TRACKING.err], y[TRACKING.progress], y[TRACKING.segment])

    def _remember(self, context, discrete_state) -> None:
        log = discrete_state.get_mutable_value(self._log)
        tracking = self._out.Eval(context)
        measured = slice(TRACKING.ref.start, TRACKING.progress.stop)  # all but the segment
        log[measured] = tracking[measured]
        advance_anchors(log[TRACKING.segment], tracking[TRACKING.segment], self._projector.n)
