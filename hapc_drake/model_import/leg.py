"""One leg of the sagittal plant from an imported model: where its joints are and the mass
properties of its three links (thigh, shank, and the foot lumped onto the shank at zero ankle,
subtalar and mtp angles)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hapc_drake.model_import.mass_properties import MassProperties, lump
from hapc_drake.model_import.osim_reader import OsimModel

FOOT_BODIES = ("talus", "calcn", "toes")


@dataclass(frozen=True)
class Leg:
    """A leg in the pelvis's frame (m): the femur's origin (hip centre), the tibia's in the
    femur (the knee at angle 0), the talus's in the tibia (the ankle); each joint's frame in its
    child; the femur's and tibia's mass properties and the foot's in the tibia's frame."""

    side: str
    hip_in_pelvis_m: np.ndarray
    knee_in_femur_m: np.ndarray
    ankle_in_tibia_m: np.ndarray
    hip_pivot_m: np.ndarray
    knee_pivot_m: np.ndarray
    femur: MassProperties
    tibia: MassProperties
    foot: MassProperties
    foot_bodies: tuple[str, ...]


def _in_frame(model: OsimModel, body: str, frame: str) -> tuple[np.ndarray, np.ndarray]:
    """Rotation and origin of `body` in the frame of the body `frame`, at zero angles."""
    b, f = model.bodies[body], model.bodies[frame]
    R = f.rotation_in_pelvis.T
    return R @ b.rotation_in_pelvis, R @ (b.origin_in_pelvis_m - f.origin_in_pelvis_m)


def leg(model: OsimModel, side: str) -> Leg:
    """The `side` ("r" or "l") leg of the plant, from the model's bodies and joints."""
    femur, tibia = f"femur_{side}", f"tibia_{side}"
    foot = tuple(f"{b}_{side}" for b in FOOT_BODIES)
    parts = [(model.bodies[b].mass, *_in_frame(model, b, tibia)) for b in foot]
    return Leg(side,
               hip_in_pelvis_m=model.joint_of(femur).location_in_parent_m,
               knee_in_femur_m=model.joint_of(tibia).location_in_parent_m,
               ankle_in_tibia_m=model.joint_of(foot[0]).location_in_parent_m,
               hip_pivot_m=model.joint_of(femur).pivot_in_child_m,
               knee_pivot_m=model.joint_of(tibia).pivot_in_child_m,
               femur=model.bodies[femur].mass, tibia=model.bodies[tibia].mass,
               foot=lump(parts), foot_bodies=foot)
