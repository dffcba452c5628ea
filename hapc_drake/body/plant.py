"""The simulated body: the sagittal two-leg gait1018-derived model with H3-like exoskeleton
links, scaled to the subject (or the subject's own imported model), as a Drake MultibodyPlant
with the pelvis fixed."""

import functools
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlant, MultibodyPlantConfig
from pydrake.multibody.tree import PdControllerGains
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator, SimulatorConfig
from pydrake.systems.framework import DiagramBuilder

from hapc_drake.body.treadmill import ANKLE_JOINTS, add_treadmill
from hapc_drake.config.data_files import models_dir
from hapc_drake.config.model_folder import SDF_FILE
from hapc_drake.config.scenario import ERROR_CONTROLLED, PlantConfig, TreadmillConfig
from hapc_drake.config.subject import Subject
from hapc_drake.config.typed_yaml import ConfigError
from hapc_drake.ports import JOINT_NAMES

MODEL_FILE = "leg_h3.sdf"
REFERENCE_MASS_KG = 75.1646  # gait10dof18musc total mass
REFERENCE_HEIGHT_M = 1.80  # stature of the generic gait2392/gait1018 subject
PELVIS_HEIGHT_M = 1.0  # the suspended leg's pelvis is held on a frame this high
SDF_JOINT = {"right_hip": "hip_r", "right_knee": "knee_r",
             "left_hip": "hip_l", "left_knee": "knee_l"}


def _scale_pose(element: ET.Element, length: float) -> None:
    values = [float(v) for v in element.text.split()]
    values[:3] = [v * length for v in values[:3]]
    element.text = " ".join(f"{v:.6g}" for v in values)


def scaled_model_sdf(subject: Subject) -> str:
    """The model's SDFormat text scaled to the subject: lengths by height, human segment masses
    by body mass (inertias by mass·length²); exoskeleton links keep their own masses. A subject
    with its own model (`hapc model import`) gets that model's text as it is."""
    if subject.model:
        return (Path(subject.model) / SDF_FILE).read_text(encoding="utf-8")
    length = subject.height_m / REFERENCE_HEIGHT_M
    mass = subject.mass_kg / REFERENCE_MASS_KG
    root = ET.parse(models_dir() / MODEL_FILE).getroot()
    for link in root.iter("link"):
        is_exo = link.get("name").startswith("exo_")
        for pose in link.iter("pose"):
            _scale_pose(pose, length)
        for geometry_length in link.iter("length"):
            geometry_length.text = f"{float(geometry_length.text) * length:.6g}"
        m_scale = 1.0 if is_exo else mass
        for m in link.iter("mass"):
            m.text = f"{float(m.text) * m_scale:.6g}"
        for inertia in link.iter("inertia"):
            for entry in inertia:
                entry.text = f"{float(entry.text) * m_scale * length**2:.6g}"
    return ET.tostring(root, encoding="unicode")


def welded_ankles(sdf: str) -> str:
    """The model's SDF with its ankles welded at angle 0 (the suspended leg's feet)."""
    root = ET.fromstring(sdf)
    for joint in root.iter("joint"):
        if joint.get("name") in ANKLE_JOINTS:
            joint.set("type", "fixed")
            for child in [c for c in joint if c.tag in ("axis", "pose")]:
                joint.remove(child)
    return ET.tostring(root, encoding="unicode")


def add_leg_plant(builder: DiagramBuilder, subject: Subject, config: PlantConfig,
                  treadmill: TreadmillConfig | None = None,
                  servo: tuple[float, float, float] | None = None,
                  damping: tuple[float, float] = (0.0, 0.0)) -> MultibodyPlant:
    """Add the scaled leg + exo plant (z up) to `builder`: on the treadmill of `treadmill`
    (hapc_drake.body.treadmill), or suspended (pelvis welded to the world, ankles welded)
    when it is None or says `suspended`. `servo` (kp N·m/rad, kd N·m·s/rad, limit N·m) makes
    the hip and knee motors stiff position servos (the walking torques' derivation).
    `damping` (N·m·s/rad, [hip, knee]) is the walking patient's intrinsic joint viscosity,
    which the discrete solver integrates implicitly."""
    walking = treadmill is not None and not treadmill.suspended
    plant_config = MultibodyPlantConfig(
        time_step=config.time_step_s, discrete_contact_approximation=config.discrete_solver,
        contact_model="point")
    plant, _ = AddMultibodyPlant(plant_config, builder)
    parser = Parser(plant)
    sdf = scaled_model_sdf(subject)
    if ANKLE_JOINTS[0] not in sdf:
        raise ConfigError(Path(subject.model) / SDF_FILE, "ankle_r",
                          "an ankle joint (this file was written by an older hapc model "
                          "import): import the model again")
    (model,) = parser.AddModelsFromString(sdf if walking else welded_ankles(sdf), "sdf")
    # OpenSim frames are y-up; rotate +90° about x so that y maps to the world's z (up).
    upright = RotationMatrix.MakeXRotation(np.pi / 2)
    if walking:
        add_treadmill(plant, model, treadmill, RigidTransform(upright, [0.0, 0.0, 0.0]),
                      subject.mass_kg)
        for name, kind in zip(JOINT_NAMES, (0, 1, 0, 1), strict=True):
            plant.GetJointByName(SDF_JOINT[name], model).set_default_damping(damping[kind])
        for name in JOINT_NAMES if servo else ():
            motor = plant.GetJointActuatorByName(SDF_JOINT[name], model)
            motor.set_controller_gains(PdControllerGains(p=servo[0], d=servo[1]))
            motor.set_effort_limit(servo[2])
    else:
        plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("pelvis", model),
                         RigidTransform(upright, [0.0, 0.0, PELVIS_HEIGHT_M]))
    plant.Finalize()
    return plant


def joint_index_maps(plant: MultibodyPlant) -> tuple[np.ndarray, np.ndarray]:
    """Indices into the plant's q and v of the joints in JOINT_NAMES order."""
    joints = [plant.GetJointByName(SDF_JOINT[name]) for name in JOINT_NAMES]
    return (np.array([j.position_start() for j in joints]),
            np.array([j.velocity_start() for j in joints]))


def joint_limits(plant: MultibodyPlant) -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper position limits (rad) in JOINT_NAMES order."""
    joints = [plant.GetJointByName(SDF_JOINT[name]) for name in JOINT_NAMES]
    return (np.array([j.position_lower_limits()[0] for j in joints]),
            np.array([j.position_upper_limits()[0] for j in joints]))


@functools.lru_cache(maxsize=8)
def _model(mass_kg: float, height_m: float, model: str, walking: bool):
    builder = DiagramBuilder()
    subject = Subject(mass_kg=mass_kg, height_m=height_m, model=model)
    plant = add_leg_plant(builder, subject, PlantConfig(), TreadmillConfig(suspended=not walking))
    return plant, plant.CreateDefaultContext()


def model_for_computations(subject: Subject, walking: bool = False):
    """A (plant, context) of the subject's leg + exo model for computations (mass matrix,
    inverse dynamics; `walking`: with the ankles and the treadmill), built once per body size
    and model; callers set the state they need."""
    return _model(subject.mass_kg, subject.height_m, subject.model, walking)


def _mass_matrix(subject: Subject, q: np.ndarray) -> np.ndarray:
    """The mass matrix (kg·m²) of the subject's leg + exo model at joint angles q (rad, at
    rest), rows and columns in JOINT_NAMES order."""
    plant, context = model_for_computations(subject)
    q_index, v_index = joint_index_maps(plant)
    x = np.zeros(plant.num_multibody_states())
    x[q_index] = q
    plant.SetPositionsAndVelocities(context, x)
    return plant.CalcMassMatrix(context)[np.ix_(v_index, v_index)]


def joint_inertias(subject: Subject) -> np.ndarray:
    """Inertia (kg·m²) each joint moves with the leg straight and the other joints held: the
    mass matrix diagonal, used to set the exoskeleton's critical damping."""
    return np.diag(_mass_matrix(subject, np.zeros(len(JOINT_NAMES)))).copy()


def stop_inertias(subject: Subject, plant: MultibodyPlant) -> tuple[np.ndarray, np.ndarray]:
    """Apparent inertia (kg·m², 1/diag(M⁻¹): a torque at one joint also swings the others)
    of each joint at its lower and at its upper limit, the other joints at 0, for the end
    stops. A knee's depends on its own angle only; a hip's grows as the knee bends, so the
    straight knee gives the smallest, the safe side for the stops."""
    lower, upper = joint_limits(plant)
    out = []
    for limits in (lower, upper):
        values = np.empty(len(JOINT_NAMES))
        for j in range(len(JOINT_NAMES)):
            q = np.zeros(len(JOINT_NAMES))
            q[j] = limits[j]
            values[j] = 1.0 / np.linalg.inv(_mass_matrix(subject, q))[j, j]
        out.append(values)
    return out[0], out[1]


def apply_integrator(simulator: Simulator, config: PlantConfig) -> None:
    """Integrate a continuous plant as `config` says (a discrete plant needs no integrator)."""
    if config.time_step_s > 0.0:
        return
    ApplySimulatorConfig(SimulatorConfig(
        integration_scheme=config.integrator, max_step_size=config.max_step_s,
        accuracy=config.accuracy, use_error_control=config.integrator in ERROR_CONTROLLED),
        simulator)
