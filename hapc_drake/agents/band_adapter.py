"""BandAdapter: the FES band shrinks with muscle fitness, r_fesb = r⁰_fesb·mean(μ) (paper
eq. 19), so the robot joins in earlier as the muscles tire; never below the dead band r_db."""

import numpy as np
from pydrake.systems.framework import LeafSystem

from hapc_drake.laws.fes_law import fes_band_radius


class BandAdapter(LeafSystem):
    """Input `fitness` (estimated μ per channel); state output `r_fesb` (rad), ≥ r_db.

    `adaptive=False` holds r_fesb = r⁰_fesb (HPC, FPC; also when no channel is stimulated).
    """

    def __init__(self, n_channels: int, r_fesb0: float, r_db: float, *, period_s: float,
                 adaptive: bool = True):
        super().__init__()
        self._r0, self._r_db = r_fesb0, r_db
        self._adaptive = adaptive and n_channels > 0
        self._fitness = self.DeclareVectorInputPort("fitness", n_channels)
        self._radius = self.DeclareDiscreteState(np.array([r_fesb0]))
        self.DeclareStateOutputPort("r_fesb", self._radius)
        if self._adaptive:
            self.DeclarePeriodicDiscreteUpdateEvent(period_s, 0.0, self._update)

    def _update(self, context, discrete_state) -> None:
        radius = fes_band_radius(self._r0, self._fitness.Eval(context), self._r_db)
        discrete_state.get_mutable_value(self._radius)[0] = radius
