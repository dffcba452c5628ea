"""The treadmill around the leg + exo model: the pelvis on a vertical rail, a moving belt the
feet touch through compliant point contact, the harness's body-weight support and the H3's
ankle motors. The plant parts only; the station wires them (hapc_drake.sim.station)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.geometry import AddContactMaterial, Box, HalfSpace, ProximityProperties, Sphere
from pydrake.math import RigidTransform
from pydrake.multibody.plant import CoulombFriction, MultibodyPlant
from pydrake.multibody.tree import (
    BodyIndex,
    FixedOffsetFrame,
    ModelInstanceIndex,
    PdControllerGains,
    PrismaticJoint,
    RotationalInertia,
    SpatialInertia,
)

from hapc_drake.config.scenario import TreadmillConfig

GRAVITY_M_S2 = 9.81
RAIL_JOINT, BELT_JOINT = "pelvis_height", "belt"
ANKLE_JOINTS = ("ankle_r", "ankle_l")  # the model's ankles, right then left
FOOT_BODIES = ("foot_r", "foot_l")
TORSO_BODY = "upper_body"
# The head, arms and trunk ride on the pelvis (its pitch held): their mass, the subject's less
# the leg model's, as a point above the pelvis (gait10dof18musc's torso centre of mass, about
# 0.4 m above the pelvis origin; only its weight matters on the rail).
TORSO_COM_M = np.array([-0.1, 0.4, 0.0])
TORSO_GYRATION_M2 = np.array([0.04, 0.01, 0.04])  # its inertia per kg (weld: for display only)
BELT_MASS_KG = 100.0  # the belt's own inertia; its motor holds the speed (implicit PD)
BELT_DAMPING_N_S_PER_M = 1e5  # the belt motor's velocity gain: ≤ 1 mm/s under 100 N
# Contact spheres under each foot (m, in the foot's frame relative to the ankle centre; x
# anterior, y up) for gait10dof18musc's 0.43 m tibia: heel and toe, both 0.067 m below the
# ankle (calcaneus and metatarsal heads, our reading of the model's foot bones). Centres and
# radii scale with the tibia's length.
GAIT1018_TIBIA_M = 0.43
FOOT_SPHERES = ((-0.02, -0.032, 0.035), (0.13, -0.052, 0.015))
BELT_VISUAL = (3.0, 0.6, 0.05)  # the deck drawn under the walker (m), fixed to the world
BELT_COLOUR = np.array([0.25, 0.25, 0.28, 1.0])


@dataclass(frozen=True)
class TreadmillParts:
    """Handles of the treadmill's parts in a finalised plant."""

    belt: ModelInstanceIndex
    rail_q: int  # index of the pelvis height (m) in the plant's q (and v)
    rail_v: int
    ankle_q: np.ndarray  # indices of the ankles (rad) in q, right then left
    ankle_v: np.ndarray
    belt_v: int  # index of the belt's velocity (m/s) in v
    pelvis_height_at_zero_m: float  # pelvis height with the legs straight, the soles on the belt


def ankle_pivot_length(plant: MultibodyPlant, model: ModelInstanceIndex) -> float:
    """The tibia's length (m): the ankle's distance below the knee in the model."""
    joint = plant.GetJointByName(ANKLE_JOINTS[0], model)
    return float(-joint.frame_on_child().GetFixedPoseInBodyFrame().translation()[1])


def add_treadmill(plant: MultibodyPlant, model: ModelInstanceIndex,
                  config: TreadmillConfig, rail_pose: RigidTransform, mass_kg: float) -> None:
    """Add the upper body, the rail, the belt, the foot contacts and the ankle motors to an
    unfinalised plant holding the leg model of a subject of `mass_kg` (`rail_pose`: the
    pelvis frame at height 0 in the world)."""
    legs = sum(plant.get_body(b).default_mass() for b in plant.GetBodyIndices(model)
               if not plant.get_body(b).name().startswith("exo_"))
    upper = max(mass_kg - legs, 0.0)
    torso = plant.AddRigidBody(TORSO_BODY, model, SpatialInertia.MakeFromCentralInertia(
        upper, TORSO_COM_M, RotationalInertia(*(upper * TORSO_GYRATION_M2))))
    plant.WeldFrames(plant.GetFrameByName("pelvis", model), torso.body_frame())
    rail = plant.AddFrame(FixedOffsetFrame("rail", plant.world_frame(), rail_pose))
    # The rail's axis in its own frame: the world's z (up) seen from the rotated rail frame.
    up = rail_pose.rotation().inverse().multiply(np.array([0.0, 0.0, 1.0]))
    plant.AddJoint(PrismaticJoint(RAIL_JOINT, rail, plant.GetFrameByName("pelvis", model), up))

    tibia = ankle_pivot_length(plant, model)
    scale = tibia / GAIT1018_TIBIA_M
    friction = CoulombFriction(config.friction, config.friction)
    for foot in FOOT_BODIES:
        body = plant.GetBodyByName(foot, model)
        for k, (x, y, r) in enumerate(FOOT_SPHERES):
            props = ProximityProperties()
            AddContactMaterial(dissipation=config.contact_dissipation_s_per_m,
                               point_stiffness=config.contact_stiffness_n_per_m,
                               friction=friction, properties=props)
            X = RigidTransform([scale * x, scale * y - tibia, 0.0])
            plant.RegisterCollisionGeometry(body, X, Sphere(scale * r), f"{foot}_contact{k}",
                                            props)

    belt_model = plant.AddModelInstance("treadmill")
    belt = plant.AddRigidBody("belt", belt_model, SpatialInertia.SolidBoxWithMass(
        BELT_MASS_KG, *BELT_VISUAL))
    joint = plant.AddJoint(PrismaticJoint(BELT_JOINT, plant.world_frame(), belt.body_frame(),
                                          [1.0, 0.0, 0.0]))
    motor = plant.AddJointActuator("belt_motor", joint)
    motor.set_controller_gains(PdControllerGains(p=0.0, d=BELT_DAMPING_N_S_PER_M))
    props = ProximityProperties()
    AddContactMaterial(dissipation=config.contact_dissipation_s_per_m,
                       point_stiffness=config.contact_stiffness_n_per_m, friction=friction,
                       properties=props)
    plant.RegisterCollisionGeometry(belt, HalfSpace.MakePose([0, 0, 1], [0, 0, 0]),
                                    HalfSpace(), "belt_surface", props)
    deck = RigidTransform([0.0, 0.0, -0.5 * BELT_VISUAL[2]])
    plant.RegisterVisualGeometry(plant.world_body(), deck, Box(*BELT_VISUAL), "treadmill_deck",
                                 BELT_COLOUR)

    for name in ANKLE_JOINTS:
        ankle = plant.AddJointActuator(f"{name}_motor", plant.GetJointByName(name, model),
                                       config.ankle_torque_limit_nm)
        ankle.set_controller_gains(PdControllerGains(p=config.ankle_kp_nm_per_rad,
                                                     d=config.ankle_kd_nm_s_per_rad))


def treadmill_parts(plant: MultibodyPlant, model: ModelInstanceIndex) -> TreadmillParts:
    """The treadmill's indices in a finalised plant built by `add_treadmill`."""
    rail = plant.GetJointByName(RAIL_JOINT)
    ankles = [plant.GetJointByName(n, model) for n in ANKLE_JOINTS]
    belt = plant.GetJointByName(BELT_JOINT)
    return TreadmillParts(
        belt=belt.model_instance(), rail_q=rail.position_start(), rail_v=rail.velocity_start(),
        ankle_q=np.array([a.position_start() for a in ankles]),
        ankle_v=np.array([a.velocity_start() for a in ankles]),
        belt_v=belt.velocity_start(),
        pelvis_height_at_zero_m=stand_on_belt(plant, plant.CreateDefaultContext()))


def stand_on_belt(plant: MultibodyPlant, context) -> float:
    """Put the pelvis at the height (m, returned) where the lower sole, at the joints' angles
    in `context`, touches the belt."""
    rail = plant.GetJointByName(RAIL_JOINT)
    rail.set_translation(context, 0.0)
    height = -min(sole_height(plant, context, foot) for foot in FOOT_BODIES)
    rail.set_translation(context, height)
    return height


def sole_height(plant: MultibodyPlant, context, foot: str) -> float:
    """The lowest point (m, world z) of a foot's contact spheres in the plant's state."""
    body = plant.GetBodyByName(foot)
    X_WB = plant.EvalBodyPoseInWorld(context, body)
    tibia = ankle_pivot_length(plant, body.model_instance())
    scale = tibia / GAIT1018_TIBIA_M
    heights = [X_WB.multiply(np.array([scale * x, scale * y - tibia, 0.0]))[2] - scale * r
               for x, y, r in FOOT_SPHERES]
    return float(min(heights))


def exo_mass_kg(plant: MultibodyPlant) -> float:
    """The H3 links' mass (kg) in the plant."""
    bodies = (plant.get_body(BodyIndex(b)) for b in range(plant.num_bodies()))
    return float(sum(b.default_mass() for b in bodies if b.name().startswith("exo_")))


def harness_force_n(config: TreadmillConfig, mass_kg: float, exo_kg: float) -> float:
    """The harness's constant upward force (N): the supported fraction of the subject's weight,
    and the H3's own weight, which the treadmill frame carries (0 support = the subject's full
    body weight on their legs)."""
    return (config.body_weight_support * mass_kg + exo_kg) * GRAVITY_M_S2


STANCE_SPEED_PHASES = (0.2, 0.5)  # mid-stance of the path: the foot flat on the belt


def stance_foot_speed(plant: MultibodyPlant, context, right_leg_at, period_s: float) -> float:
    """The speed (m/s) at which the right ankle centre moves back relative to the pelvis over
    mid-stance (STANCE_SPEED_PHASES) when the leg follows `right_leg_at(phase)` → (hip, knee,
    ankle) rad in a cycle of `period_s`: the belt speed on which that foot does not slip."""
    model = plant.GetBodyByName(FOOT_BODIES[0]).model_instance()
    joints = [plant.GetJointByName(n, model) for n in ("hip_r", "knee_r", ANKLE_JOINTS[0])]
    foot = plant.GetBodyByName(FOOT_BODIES[0])
    tibia = ankle_pivot_length(plant, model)
    x = []
    for phase in STANCE_SPEED_PHASES:
        for joint, angle in zip(joints, right_leg_at(phase), strict=True):
            joint.set_angle(context, float(angle))
        x.append(plant.EvalBodyPoseInWorld(context, foot).multiply([0.0, -tibia, 0.0])[0])
    span = STANCE_SPEED_PHASES[1] - STANCE_SPEED_PHASES[0]
    return float((x[0] - x[1]) / (span * period_s))
