"""GroundReactions: the belt's force on each foot, summed over the foot's contacts, and its
centre of pressure, from the plant's contact results (N and m, world frame: up and forward
positive; the belt's surface at height 0)."""

import numpy as np
from pydrake.multibody.plant import ContactResults, MultibodyPlant
from pydrake.systems.framework import BasicVector, LeafSystem

from hapc_drake.body.treadmill import FOOT_BODIES
from hapc_drake.packed import VectorLayout

# right, left each: vertical and fore-aft force (N), centre of pressure's fore-aft place (m)
GROUND_REACTIONS = VectorLayout("ground reactions", vertical=2, fore_aft=2, cop=2)
# The station's sim.body_state: the pelvis height above the belt (m), the ankles r, l (rad).
BODY_STATE = VectorLayout("body state", pelvis_height=1, ankle=2)


def foot_forces(results: ContactResults, feet: tuple[int, ...]) -> tuple[np.ndarray, np.ndarray]:
    """(feet, 3) world-frame force (N) on each foot body (by body index) from the contacts,
    and (feet,) the fore-aft place (m) of each foot's centre of pressure (its contact points
    weighted by their vertical force; 0 for a foot in the air)."""
    force_sum, moment = np.zeros((len(feet), 3)), np.zeros(len(feet))
    for i in range(results.num_point_pair_contacts()):
        info = results.point_pair_contact_info(i)
        force = info.contact_force()  # on body B, at the contact point, in the world frame
        a, b = int(info.bodyA_index()), int(info.bodyB_index())
        for k, foot in enumerate(feet):
            sign = 1.0 if foot == b else -1.0 if foot == a else 0.0
            force_sum[k] += sign * force
            moment[k] += sign * force[2] * info.contact_point()[0]
    loaded = force_sum[:, 2] > 0.0
    cop = np.where(loaded, moment / np.where(loaded, force_sum[:, 2], 1.0), 0.0)
    return force_sum, cop


class GroundReactions(LeafSystem):
    """Input `contact_results` (the plant's); output `ground_reactions` (layout
    GROUND_REACTIONS: vertical and fore-aft force in N and the centre of pressure in m, right
    foot then left)."""

    def __init__(self, plant: MultibodyPlant):
        super().__init__()
        self._feet = tuple(int(plant.GetBodyByName(f).index()) for f in FOOT_BODIES)
        self._results = self.DeclareAbstractInputPort("contact_results",
                                                      plant.get_contact_results_output_port()
                                                      .Allocate())
        self.DeclareVectorOutputPort("ground_reactions", BasicVector(GROUND_REACTIONS.size),
                                     self._calc, {self.all_input_ports_ticket()})

    def _calc(self, context, output) -> None:
        forces, cop = foot_forces(self._results.Eval(context), self._feet)
        output.SetFromVector(GROUND_REACTIONS.pack(vertical=forces[:, 2], fore_aft=forces[:, 0],
                                                   cop=cop))
