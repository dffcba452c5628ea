"""The plant's SDFormat text from an imported model: the pelvis, per leg the thigh, the shank and
the lumped foot with the model's masses, centres of mass, inertias and joint locations, and the
H3 exoskeleton links (our masses) welded to thigh and shank; hip and knee are pins at the
model's joint frames with the H3's ranges and torque limit."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hapc_drake.body.exo_h3 import H3_JOINT_RANGES_RAD, H3_TORQUE_LIMIT_NM
from hapc_drake.model_import.leg import Leg, leg
from hapc_drake.model_import.mass_properties import MassProperties
from hapc_drake.model_import.osim_reader import SIDES, OsimModel

MODEL_NAME = "leg_h3"
# gait10dof18musc's sizes (m) that the display rods and the H3 links below were drawn for: the
# hip's |z| in the pelvis, the knee's |y| in the femur, the ankle's |y| in the tibia (OpenSim
# project, Ajay Seth et al., CC BY 3.0). A model's own sizes over these scale them.
GAIT1018_SIZE_M = {"pelvis": 0.0835, "femur": 0.3958207, "tibia": 0.43}
SKIN = "0.8 0.7 0.6 0.5"
ANKLE_RANGE_RAD = np.deg2rad([-30.0, 30.0])  # the H3's ankle range (dorsiflexion +)
EXO_BLUE = "0.2 0.3 0.8 1"


@dataclass(frozen=True)
class Rod:
    """A display cylinder of a link as drawn for gait10dof18musc's right leg (z mirrored on the
    left): centre (m) and roll-pitch-yaw (rad) in the link, radius and length (m). Its centre
    and length scale with its segment's size; the radius stays."""

    segment: str
    xyz: tuple[float, float, float]
    rpy: tuple[float, float, float]
    radius: float
    length: float
    colour: str


ALONG_Y = (1.5708, 0.0, 0.0)
ALONG_X = (0.0, 1.5708, 0.0)
RODS = {"pelvis": Rod("pelvis", (-0.0707, -0.03, 0.0), (0.0, 0.0, 0.0), 0.07, 0.26, SKIN),
        "femur": Rod("femur", (0.0, -0.2, 0.0), ALONG_Y, 0.05, 0.4, SKIN),
        "tibia": Rod("tibia", (0.0, -0.215, 0.0), ALONG_Y, 0.04, 0.43, SKIN),
        "foot": Rod("tibia", (0.065, -0.46, 0.008), ALONG_X, 0.03, 0.24, SKIN),
        "exo_thigh": Rod("femur", (0.0, -0.2, 0.09), ALONG_Y, 0.02, 0.4, EXO_BLUE),
        "exo_shank": Rod("tibia", (0.0, -0.215, 0.08), ALONG_Y, 0.02, 0.43, EXO_BLUE)}


@dataclass(frozen=True)
class ExoLink:
    """An H3 link welded to a leg segment: our assumed mass (kg), centre of mass (m, right
    side; z mirrored on the left) and principal inertias (kg·m²) as sized for
    gait10dof18musc's segment. On a segment of another size the centre scales with it and the
    inertias with its square; the mass stays."""

    name: str
    segment: str
    mass_kg: float
    com_m: tuple[float, float, float]
    inertia_kg_m2: tuple[float, float, float]


# Our assumptions for the Technaid Exo-H3 (about 17 kg in all): the thigh link carries the knee
# motor, the shank link the ankle motor and the foot plate.
H3_LINKS = (ExoLink("exo_thigh", "femur", 3.0, (0.0, -0.25, 0.09), (0.04, 0.005, 0.04)),
            ExoLink("exo_shank", "tibia", 2.5, (0.0, -0.25, 0.08), (0.038521, 0.004, 0.038521)))


def _n(x: float) -> str:
    """A number for the SDF: 6 significant digits, no negative zero."""
    return f"{float(x) + 0.0:.6g}"


def _xyz(v) -> str:
    return " ".join(_n(x) for x in v)


def _inertial(mass: MassProperties) -> list[str]:
    xx, yy, zz, xy, xz, yz = mass.inertia_kg_m2
    return ["      <inertial>",
            f"        <pose>{_xyz(mass.com_m)} 0 0 0</pose>",
            f"        <mass>{_n(mass.mass_kg)}</mass>",
            f"        <inertia><ixx>{_n(xx)}</ixx><iyy>{_n(yy)}</iyy><izz>{_n(zz)}</izz>"
            f"<ixy>{_n(xy)}</ixy><ixz>{_n(xz)}</ixz><iyz>{_n(yz)}</iyz></inertia>",
            "      </inertial>"]


def _visual(name: str, rod: Rod, scale: float, mirror: float) -> list[str]:
    centre = scale * np.array([rod.xyz[0], rod.xyz[1], mirror * rod.xyz[2]])
    return [f'      <visual name="{name}_visual">',
            f"        <pose>{_xyz(centre)} {_xyz(rod.rpy)}</pose>",
            f"        <geometry><cylinder><radius>{_n(rod.radius)}</radius><length>"
            f"{_n(scale * rod.length)}</length></cylinder></geometry>",
            f"        <material><diffuse>{rod.colour}</diffuse></material>",
            "      </visual>"]


def _link(name: str, pose: np.ndarray, mass: MassProperties, visual: list[str]) -> list[str]:
    return [f'    <link name="{name}">', f"      <pose>{_xyz(pose)} 0 0 0</pose>",
            *_inertial(mass), *visual, "    </link>"]


def _pin(name: str, parent: str, child: str, pivot: np.ndarray, axis: str,
         limits: np.ndarray, effort: float = H3_TORQUE_LIMIT_NM) -> list[str]:
    """A revolute joint; `effort` 0 declares no motor (the parser adds none)."""
    return [f'    <joint name="{name}" type="revolute">',
            f"      <parent>{parent}</parent><child>{child}</child>",
            f"      <pose>{_xyz(pivot)} 0 0 0</pose>",
            f"      <axis><xyz>{axis}</xyz><limit><lower>{limits[0]:.6f}</lower><upper>"
            f"{limits[1]:.6f}</upper><effort>{effort:g}</effort></limit></axis>",
            "    </joint>"]


def _weld(name: str, parent: str, child: str) -> str:
    return (f'    <joint name="{name}" type="fixed"><parent>{parent}</parent>'
            f"<child>{child}</child></joint>")


def sizes(g: Leg) -> dict[str, float]:
    """The leg's sizes over gait10dof18musc's (GAIT1018_SIZE_M), per segment."""
    own = {"pelvis": abs(g.hip_in_pelvis_m[2]), "femur": abs(g.knee_in_femur_m[1]),
           "tibia": abs(g.ankle_in_tibia_m[1])}
    return {k: own[k] / GAIT1018_SIZE_M[k] for k in own}


def _leg_lines(g: Leg) -> list[str]:
    s, scale = g.side, sizes(g)
    mirror = 1.0 if s == "r" else -1.0
    poses = {"femur": g.hip_in_pelvis_m, "tibia": g.hip_in_pelvis_m + g.knee_in_femur_m}
    lines = []
    for part, mass, frame in (("femur", g.femur, "femur"), ("tibia", g.tibia, "tibia"),
                              ("foot", g.foot, "tibia")):
        rod = RODS[part]
        lines += _link(f"{part}_{s}", poses[frame], mass,
                       _visual(f"{part}_{s}", rod, scale[rod.segment], mirror))
    for link in H3_LINKS:
        ratio = scale[link.segment]
        com = ratio * np.array([link.com_m[0], link.com_m[1], mirror * link.com_m[2]])
        inertia = ratio**2 * np.array([*link.inertia_kg_m2, 0.0, 0.0, 0.0])
        rod = RODS[link.name]
        lines += _link(f"{link.name}_{s}", poses[link.segment],
                       MassProperties(link.mass_kg, com, inertia),
                       _visual(f"{link.name}_{s}", rod, scale[rod.segment], mirror))
    hip_range, knee_range = H3_JOINT_RANGES_RAD[0], H3_JOINT_RANGES_RAD[1]
    lines += _pin(f"hip_{s}", "pelvis", f"femur_{s}", g.hip_pivot_m, "0 0 1", hip_range)
    lines += _pin(f"knee_{s}", f"femur_{s}", f"tibia_{s}", g.knee_pivot_m, "0 0 -1", knee_range)
    # The foot's frame is the tibia's at ankle angle 0, so the ankle's pivot in it is the
    # ankle centre in the tibia. Its motor is the treadmill station's (hapc_drake.body).
    lines += _pin(f"ankle_{s}", f"tibia_{s}", f"foot_{s}", g.ankle_in_tibia_m, "0 0 1",
                  ANKLE_RANGE_RAD, effort=0.0)
    lines += [_weld(f"{link.name}_weld_{s}", f"{link.segment}_{s}", f"{link.name}_{s}")
              for link in H3_LINKS]
    return lines


def header(model: OsimModel) -> list[str]:
    """The comment lines at the head of the SDF (no `--`, which XML comments cannot hold)."""
    src = model.source
    return [
        "Sagittal two-leg model with an H3-like exoskeleton. Frames follow OpenSim (x anterior,",
        "y up, z right); the Python loader welds the pelvis to the world (y up -> z up).",
        f"Written by hapc model import from {src.file} (model {src.model_name}, sha256",
        f"{src.sha256[:16]}...); do not edit. Segment masses, centres of mass, inertias",
        "(about the COM) and joint centres are the model's, read with OpenSim; the model",
        "family is OpenSim's gait10dof18musc (Ajay Seth et al., CC BY 3.0). The foot (talus,",
        "calcn, toes) is lumped, on an ankle pin at the model's ankle centre (dorsiflexion +,",
        "the H3's range, no motor here: the loader welds it for the suspended leg and drives",
        "it on the treadmill); the foot's frame is the tibia's at ankle 0. The knee is a pin at",
        "the tibia's joint frame at knee angle 0 (the model's knee centre moves a little with",
        "the angle: segments.yaml). Hip and knee: the H3's ranges and 50 N m torque limit.",
        "Exoskeleton link masses are our assumptions for the Technaid Exo-H3 (total about",
        "17 kg; the thigh link carries the knee motor, the shank link the ankle motor and foot",
        "plate); their centres, inertias and display rods follow the segment's size.",
    ]


def sdf_text(model: OsimModel) -> str:
    """The SDFormat model file of the plant for `model` (joints in the port order)."""
    legs = [leg(model, side) for side in SIDES]
    pelvis = _visual("pelvis", RODS["pelvis"], sizes(legs[0])["pelvis"], 1.0)
    lines = ['<?xml version="1.0"?>', "<!-- " + "\n     ".join(header(model)) + " -->",
             '<sdf version="1.9">', f'  <model name="{MODEL_NAME}">',
             *_link("pelvis", np.zeros(3), model.bodies["pelvis"].mass, pelvis)]
    for g in legs:
        lines += _leg_lines(g)
    lines += ["  </model>", "</sdf>"]
    return "\n".join(lines) + "\n"
