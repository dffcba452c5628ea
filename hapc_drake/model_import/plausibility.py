"""What `hapc model import` accepts of the model OpenSim read: every body's mass properties,
the joints' places, the legs' lengths and the FES muscles, against the plausibility ranges of
hapc_drake.config.model_plausibility (the same ranges a `model:` folder is loaded with)."""

from __future__ import annotations

from pathlib import Path

from hapc_drake.config.model_folder import SIDES
from hapc_drake.config.model_plausibility import (
    HIP_SPACING_M,
    MOMENT_ARM_M,
    MTU_LENGTH_M,
    MUSCLE_PARAMETERS,
    OFFSET_M,
    SEGMENT_LENGTH_M,
    TOTAL_MASS_KG,
    drawn_bodies,
    mass_properties,
    number,
    sweep,
    vector,
)
from hapc_drake.config.typed_yaml import Checker
from hapc_drake.model_import.osim_reader import OsimModel


def check_osim_model(model: OsimModel, file: Path | str) -> None:
    """Every body's mass properties, the total mass, every joint's location, the legs'
    segment lengths and every FES muscle's parameters, sweeps and path points of `model` (read
    from `file`, which the messages name, with OpenSim's names for the fields)."""
    check = Checker(file)
    for name, body in model.bodies.items():
        m = body.mass
        mass_properties(check.at(name), m.mass_kg, m.com_m, m.inertia_kg_m2,
                        ("mass", "mass_center", "inertia"))
    number(check, "total mass (all bodies)", model.total_mass_kg, TOTAL_MASS_KG)
    for name, joint in model.joints.items():
        at = check.at(name)
        vector(at, "location_in_parent", joint.location_in_parent_m, OFFSET_M)
        vector(at, "child_frame", joint.pivot_in_child_m, OFFSET_M)
        travel = joint.child_origin_by_flexion_m
        for row in [] if travel is None else travel:
            vector(at, f"child origin at {row[0]:g}°", row[1:], OFFSET_M)
    for side in SIDES:
        for child, axis, what, bound in ((f"femur_{side}", 2, "hip spacing (|z|)", HIP_SPACING_M),
                                         (f"tibia_{side}", 1, "thigh length (|y|)",
                                          SEGMENT_LENGTH_M),
                                         (f"talus_{side}", 1, "shank length (|y|)",
                                          SEGMENT_LENGTH_M)):
            joint = model.joint_of(child)
            value = abs(float(joint.location_in_parent_m[axis]))
            check.at(joint.name).require(bound.allows(value), "location_in_parent",
                                         f"a {what} {bound.text()}", value)
    for name, muscle in model.muscles.items():
        at = check.at(name)
        for ours, (theirs, bound) in MUSCLE_PARAMETERS.items():
            number(at, theirs, getattr(muscle, ours), bound)
        for joint, s in muscle.sweeps.items():
            sweep(at, f"length[{joint}]", s.angles_deg, s.mtu_length_m, MTU_LENGTH_M)
            sweep(at, f"moment_arm[{joint}]", s.angles_deg, s.moment_arm_m, MOMENT_ARM_M)
        allowed = drawn_bodies(name[-1])
        for i, point in enumerate(muscle.path_points):
            at.require(point.body in allowed, f"path_points[{i}]",
                       f"on {', '.join(allowed)} (the links its drawing follows)", point.body)
            vector(at, f"path_points[{i}]", point.location_m, OFFSET_M)
