"""PathTracker: the reference point on the closed hip–knee path (the closest point, paper
eq. 1), the path error and the gait progress of each leg."""

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from hapc_drake.laws.jit import jit
from hapc_drake.laws.path_projection import PathProjector, track_legs
from hapc_drake.packed import VectorLayout
from hapc_drake.ports import N_JOINTS, N_LEGS

# The `tracking` output, and the controller's hold of it (the value of the last tick).
TRACKING = VectorLayout(
    "tracking",
    ref=N_JOINTS,  # reference point q_ref (rad)
    err=N_JOINTS,  # path error ε = q_ref − q_act (rad)
    tangent=N_JOINTS,  # per leg the (hip, knee) unit tangent of the path at q_ref
    progress=N_LEGS,  # s per leg in [0, 1)
    valid=1,  # 1 in every output; 0 in the hold before the first tick (no previous point)
)
# The layout's parts as plain ints, which the compiled tick freezes.
(REF0, REF1), (ERR0, ERR1), (TANGENT0, TANGENT1), (PROGRESS0, PROGRESS1) = (
    TRACKING.span(p) for p in ("ref", "err", "tangent", "progress"))
VALID = TRACKING.index("valid")


class PathTracker(LeafSystem):
    """Inputs joint.position (rad) and `tracking.previous` (layout TRACKING: the last tick's
    output, held by the controller); output `tracking` (layout TRACKING), computed once per
    tick from the current joints. The tracker keeps no state of its own: its memory is the
    hold (hapc_drake.controller.diagram).

    The reference point is the closest point of the whole path. Where the path nearly meets
    itself, two branches can be about as close: a branch within `tie` (rad) of the closest
    that is continuous with the last tick's reference point (nearest in progress) keeps the
    reference, so it does not flicker between branches.
    """

    def __init__(self, path_points: np.ndarray, tie: float):
        super().__init__()
        self._path = PathProjector(path_points, tie).kernel_arguments  # built once
        self._q = self.DeclareVectorInputPort("joint.position", N_JOINTS)
        self._previous = self.DeclareVectorInputPort("tracking.previous", TRACKING.size)
        self.DeclareVectorOutputPort("tracking", BasicVector(TRACKING.size), self._calc,
                                     {self.all_input_ports_ticket()})

    def _calc(self, context, output) -> None:
        track_tick(self._q.Eval(context), self._previous.Eval(context),
                   *self._path, output.get_mutable_value())


@jit
def track_tick(q, previous, x, y, dx, dy, inv_len_sq, tie, t, d, out) -> None:
    """`track_legs` into `out` (layout TRACKING), continuing from the previous output's
    progress where it is valid."""
    s_prev = np.full(N_LEGS, -1.0)
    if previous[VALID] > 0.5:
        s_prev[:] = previous[PROGRESS0:PROGRESS1]
    track_legs(q, s_prev, x, y, dx, dy, inv_len_sq, tie, t, d, out[REF0:REF1], out[ERR0:ERR1],
               out[TANGENT0:TANGENT1], out[PROGRESS0:PROGRESS1])
    out[VALID] = 1.0
