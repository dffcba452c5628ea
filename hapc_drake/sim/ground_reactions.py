"""GroundReactions: the belt's force on each foot, summed over the foot's contacts, from the
plant's contact results (N, world frame: up and forward positive)."""

import numpy as np
from pydrake.multibody.plant import ContactResults, MultibodyPlant
from pydrake.systems.framework import BasicVector, LeafSystem

from hapc_drake.body.treadmill import FOOT_BODIES
from hapc_drake.packed import VectorLayout

GROUND_REACTIONS = VectorLayout("ground reactions", vertical=2, fore_aft=2)  # right, left


def foot_forces(results: ContactResults, feet: tuple[int, ...]) -> np.ndarray:
    """(feet, 3) world-frame force (N) on each foot body (by body index) from the contacts."""
    out = np.zeros((len(feet), 3))
    for i in range(results.num_point_pair_contacts()):
        info = results.point_pair_contact_info(i)
        force = info.contact_force()  # on body B, at the contact point, in the world frame
        a, b = int(info.bodyA_index()), int(info.bodyB_index())
        for k, foot in enumerate(feet):
            if foot == b:
                out[k] += force
            elif foot == a:
                out[k] -= force
    return out


class GroundReactions(LeafSystem):
    """Input `contact_results` (the plant's); output `ground_reactions` (layout
    GROUND_REACTIONS, N: vertical then fore-aft, right foot then left)."""

    def __init__(self, plant: MultibodyPlant):
        super().__init__()
        self._feet = tuple(int(plant.GetBodyByName(f).index()) for f in FOOT_BODIES)
        self._results = self.DeclareAbstractInputPort("contact_results",
                                                      plant.get_contact_results_output_port()
                                                      .Allocate())
        self.DeclareVectorOutputPort("ground_reactions", BasicVector(GROUND_REACTIONS.size),
                                     self._calc, {self.all_input_ports_ticket()})

    def _calc(self, context, output) -> None:
        forces = foot_forces(self._results.Eval(context), self._feet)
        output.SetFromVector(np.concatenate([forces[:, 2], forces[:, 0]]))
