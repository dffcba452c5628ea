"""Read an OpenSim model of the gait10dof18musc family with OpenSim itself (the optional `opensim`
package) into plain dataclasses: every body's mass properties and placement, every joint's
location, and the FES muscles' parameters with their moment-arm and MTU-length sweeps as OpenSim
computes them (`computeMomentArm`, `getLength`), in our signs (hip and knee flexion +)."""

from __future__ import annotations

import hashlib
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hapc_drake.cli.common import CommandError
from hapc_drake.config.model_folder import LEG_CHAIN, MUSCLE_JOINTS, SIDES
from hapc_drake.model_import.mass_properties import MassProperties

INSTALL_HINT = "pip install 'hapc-drake[opensim]' (from a checkout: pip install '.[opensim]')"
PARALLEL_BODIES = ("femur", "tibia")  # their frames become the plant's links: parallel at zero
FLEXION_JOINT_TYPES = ("PinJoint", "CustomJoint")
ROTATION_TOLERANCE = 1e-6  # rad, for "the frames are parallel" and "about z"
CROSSING_TOLERANCE_M = 1e-4  # a moment arm below this about a joint: the muscle does not cross it


@dataclass(frozen=True)
class FlexionCoordinate:
    """One of our two joints as OpenSim's coordinate: ours = sign × OpenSim's; swept on a grid
    of our angles (deg), the other coordinates at 0."""

    joint: str  # ours: hip, knee
    coordinate: str  # OpenSim's, without the side
    child: str  # the leg body it turns
    sign: float
    grid_deg: tuple[float, ...]


FLEXION = {
    "hip": FlexionCoordinate("hip", "hip_flexion", "femur", 1.0,
                             tuple(float(a) for a in range(-30, 121, 15))),
    "knee": FlexionCoordinate("knee", "knee_angle", "tibia", -1.0,
                              tuple(float(a) for a in range(-10, 121, 10))),
}
# The muscles imported (gait10dof18musc's names, per side) and the joints each crosses.


@dataclass(frozen=True)
class Body:
    """A body's mass properties and, with every coordinate at 0, its frame in the pelvis's."""

    name: str
    mass: MassProperties
    rotation_in_pelvis: np.ndarray  # 3×3
    origin_in_pelvis_m: np.ndarray


@dataclass(frozen=True)
class Joint:
    """A joint between two bodies: where the child's origin is in the parent's frame with every
    coordinate at 0, where the joint's own frame is in the child's, and, for a hip or knee whose
    centre moves with its angle, the child's origin over our flexion grid (deg, x, y, z m)."""

    name: str
    kind: str
    parent: str
    child: str
    coordinates: tuple[str, ...]
    location_in_parent_m: np.ndarray
    pivot_in_child_m: np.ndarray
    child_origin_by_flexion_m: np.ndarray | None


@dataclass(frozen=True)
class Sweep:
    """A muscle's MTU length (m) and moment arm (m, + = flexor) over our angle of one joint."""

    joint: str
    angles_deg: np.ndarray
    mtu_length_m: np.ndarray
    moment_arm_m: np.ndarray


@dataclass(frozen=True)
class PathPoint:
    """A point of a muscle's path with every coordinate at 0, in its body's frame (m)."""

    body: str
    location_m: np.ndarray


@dataclass(frozen=True)
class Muscle:
    """One muscle's Hill parameters, its sweeps over the joints it crosses, and its path at zero
    angles: the fixed points and the moving ones where they are at 0; the conditional points
    (on the path over part of a coordinate's range only) left out."""

    name: str
    kind: str
    max_isometric_force_n: float
    optimal_fiber_length_m: float
    tendon_slack_length_m: float
    pennation_angle_rad: float
    max_contraction_velocity_lopt_per_s: float
    sweeps: dict[str, Sweep]
    path_points: tuple[PathPoint, ...]


@dataclass(frozen=True)
class Source:
    """Which file was imported, and with which OpenSim."""

    file: str
    model_name: str
    sha256: str
    opensim_version: str


@dataclass(frozen=True)
class OsimModel:
    """What the plant and the FES muscles need from an OpenSim model."""

    source: Source
    total_mass_kg: float
    bodies: dict[str, Body]
    joints: dict[str, Joint]
    muscles: dict[str, Muscle]

    def joint_of(self, child: str) -> Joint:
        """The joint whose child is the body `child`."""
        return next(j for j in self.joints.values() if j.child == child)


def import_opensim():
    """The opensim module, or a CommandError saying how to install it."""
    try:
        import opensim
    except ImportError as err:  # also when the wheel's libraries are missing
        raise CommandError(f"reading an OpenSim model needs the opensim package: {INSTALL_HINT} "
                           f"({err})") from None
    return opensim


def _quiet(opensim) -> None:
    """OpenSim's log held back to errors for the rest of the process: its format updates and
    missing display meshes say nothing about the import (restoring the level would log)."""
    opensim.Logger.setLevelString("error")


def _vector(v) -> np.ndarray:
    return np.array([v.get(i) for i in range(v.size())])


def _placement(opensim, state, frame, base) -> tuple[np.ndarray, np.ndarray]:
    """Rotation (3×3) and origin (m) of `frame` in `base`."""
    origin = _vector(frame.findStationLocationInAnotherFrame(state, opensim.Vec3(0.0), base))
    axes = [_vector(frame.expressVectorInAnotherFrame(state, opensim.Vec3(*e), base))
            for e in np.eye(3)]
    return np.column_stack(axes), origin


def _rotation_axis(R: np.ndarray) -> np.ndarray:
    """The unit axis of a small rotation R."""
    w = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    return w / max(np.linalg.norm(w), 1e-15)


def read_osim(path: Path, on_progress: Callable[[float, str], None] | None = None,
              shown: Path | str | None = None) -> OsimModel:
    """The model at `path`, read by OpenSim; a model the plant cannot be built from (a body,
    joint, coordinate or muscle missing, another kind of joint) raises a CommandError naming
    what is missing and what is allowed, and the file as `shown` (default: `path`). In this
    process: `hapc model import` runs it in a child (reader_process), where a crash inside
    OpenSim cannot take the command with it. The values are not judged here
    (plausibility.check_osim_model)."""
    opensim = import_opensim()
    _quiet(opensim)
    label = path if shown is None else shown
    try:
        model = opensim.Model(str(path))
        state = model.initSystem()
    except Exception as err:  # OpenSim's own exception text: keep its first real lines
        lines = [x.strip() for x in str(err).splitlines() if x.strip()]
        raise CommandError(f"{label}: OpenSim cannot read it as a model: "
                           f"{' '.join(lines[:2])[:300]}") from None
    _check_bodies_and_muscles(model, label)
    coordinates = {c.getName(): c for c in model.getCoordinateSet()}
    for c in coordinates.values():
        _set(model, state, c, 0.0)
    bodies = _bodies(opensim, model, state)
    joints = _joints(opensim, model, state, coordinates)
    _check_leg(bodies, joints, label)
    for side in SIDES:
        for flexion in FLEXION.values():
            _check_flexion(opensim, model, state, joints, coordinates, flexion, side, label)
    muscles = _muscles(opensim, model, state, coordinates, label, on_progress)
    source = Source(Path(path).name, model.getName(),
                    hashlib.sha256(Path(path).read_bytes()).hexdigest(), opensim.__version__)
    return OsimModel(source, float(model.getTotalMass(state)), bodies, joints, muscles)


def _check_bodies_and_muscles(model, path: Path) -> None:
    """Every leg body and FES muscle of both sides is there; else one line naming the missing."""
    bodies = {b.getName() for b in model.getBodySet()}
    needed = ["pelvis", *(f"{b}_{s}" for s in SIDES for b in LEG_CHAIN)]
    missing = [b for b in needed if b not in bodies]
    if missing:
        raise CommandError(f"{path}: body {', '.join(missing)} missing; a gait10dof18musc-family "
                           f"model needs the bodies {', '.join(needed)}")
    muscles = {m.getName() for m in model.getMuscles()}
    needed = [f"{m}_{s}" for s in SIDES for m in MUSCLE_JOINTS]
    missing = [m for m in needed if m not in muscles]
    if missing:
        raise CommandError(f"{path}: muscle {', '.join(missing)} missing; the FES muscles need "
                           f"{', '.join(MUSCLE_JOINTS)} on both sides (_r, _l)")


def _bodies(opensim, model, state) -> dict[str, Body]:
    """Every body's mass properties and its frame in the pelvis's at the state."""
    pelvis = model.getBodySet().get("pelvis")
    out = {}
    for b in model.getBodySet():
        rotation, origin = _placement(opensim, state, b, pelvis)
        mass = MassProperties(float(b.getMass()), _vector(b.getMassCenter()),
                              _vector(b.get_inertia()))
        out[b.getName()] = Body(b.getName(), mass, rotation, origin)
    return out


def _set(model, state, coordinate, value: float) -> None:
    """Put `coordinate` at `value` (OpenSim's units and sign) and realize the positions."""
    coordinate.setValue(state, value, False)
    model.realizePosition(state)


def _child_origin_by_flexion(opensim, model, state, coordinates, joint, parent, child
                             ) -> np.ndarray | None:
    """For a hip or knee: the child's origin in the parent over our flexion grid (rows of
    angle deg, x, y, z m) if it moves with the angle (this family's knee), else None."""
    side = child.getName()[-1]
    flexion = next((f for f in FLEXION.values() if child.getName() == f"{f.child}_{side}"), None)
    names = [joint.get_coordinates(i).getName() for i in range(joint.numCoordinates())]
    if flexion is None or f"{flexion.coordinate}_{side}" not in names:
        return None
    coordinate = coordinates[f"{flexion.coordinate}_{side}"]
    table = []
    for angle in flexion.grid_deg:
        _set(model, state, coordinate, flexion.sign * np.deg2rad(angle))
        table.append([angle, *_placement(opensim, state, child, parent)[1]])
    _set(model, state, coordinate, 0.0)
    table = np.array(table)
    return table if np.ptp(table[:, 1:], axis=0).max() > 1e-9 else None


def _joints(opensim, model, state, coordinates) -> dict[str, Joint]:
    """Every joint between two bodies (the pelvis's joint to ground left out)."""
    bodies = {b.getName() for b in model.getBodySet()}
    out = {}
    for j in model.getJointSet():
        parent = j.getParentFrame().findBaseFrame()
        child = j.getChildFrame().findBaseFrame()
        if parent.getName() not in bodies:
            continue
        _, location = _placement(opensim, state, child, parent)
        _, pivot = _placement(opensim, state, j.getChildFrame(), child)
        names = tuple(j.get_coordinates(i).getName() for i in range(j.numCoordinates()))
        moving = _child_origin_by_flexion(opensim, model, state, coordinates, j, parent, child)
        out[j.getName()] = Joint(j.getName(), j.getConcreteClassName(), parent.getName(),
                                 child.getName(), names, location, pivot, moving)
    return out


def _check_leg(bodies: dict[str, Body], joints: dict[str, Joint], path: Path) -> None:
    """Each leg body hangs from its gait10dof18musc parent, and the femur and tibia frames are
    parallel to the pelvis's at zero angles (they become the plant's links)."""
    parent_of = {j.child: j for j in joints.values()}
    for side in SIDES:
        for body, parent in LEG_CHAIN.items():
            name = f"{body}_{side}"
            want = parent if parent == "pelvis" else f"{parent}_{side}"
            got = parent_of.get(name)
            if got is None or got.parent != want:
                raise CommandError(f"{path}: body {name} hangs from "
                                   f"{'nothing' if got is None else got.parent}; a "
                                   f"gait10dof18musc-family model hangs it from {want}")
        for body in PARALLEL_BODIES:
            name = f"{body}_{side}"
            turn = np.arccos(np.clip((np.trace(bodies[name].rotation_in_pelvis) - 1) / 2, -1, 1))
            if turn > ROTATION_TOLERANCE:
                raise CommandError(f"{path}: body {name}'s frame is turned by "
                                   f"{np.rad2deg(turn):.3g}° from the pelvis's with every "
                                   "coordinate at 0; allowed: frames parallel at zero, as in "
                                   "gait10dof18musc")


def _check_flexion(opensim, model, state, joints, coordinates, flexion: FlexionCoordinate,
                   side: str, path: Path) -> None:
    """The hip or knee is a PinJoint or CustomJoint whose flexion coordinate turns its child
    about the parent's z axis (the sagittal plant's only motion)."""
    child = f"{flexion.child}_{side}"
    joint = next(j for j in joints.values() if j.child == child)
    coordinate = f"{flexion.coordinate}_{side}"
    allowed = (f"allowed: {' or '.join(FLEXION_JOINT_TYPES)} with a rotational coordinate "
               f"{coordinate} about z")
    if joint.kind not in FLEXION_JOINT_TYPES:
        raise CommandError(f"{path}: joint {joint.name} ({joint.parent} to {child}) is a "
                           f"{joint.kind}; {allowed}")
    if coordinate not in joint.coordinates:
        raise CommandError(f"{path}: joint {joint.name} has no coordinate {coordinate} (it has "
                           f"{', '.join(joint.coordinates) or 'none'}); {allowed}")
    if coordinates[coordinate].getMotionType() != opensim.Coordinate.Rotational:
        raise CommandError(f"{path}: coordinate {coordinate} of {joint.name} is not "
                           f"rotational; {allowed}")
    parent_body, child_body = (model.getBodySet().get(n) for n in (joint.parent, child))
    step = 0.1  # rad
    _set(model, state, coordinates[coordinate], step)
    turned, _ = _placement(opensim, state, child_body, parent_body)
    _set(model, state, coordinates[coordinate], 0.0)
    c, s = np.cos(step), np.sin(step)
    if not np.allclose(turned, [[c, -s, 0], [s, c, 0], [0, 0, 1]], atol=ROTATION_TOLERANCE):
        axis = ", ".join(f"{v:.3g}" for v in np.round(_rotation_axis(turned), 3) + 0.0)
        raise CommandError(f"{path}: coordinate {coordinate} turns {child} about [{axis}] in "
                           f"{joint.parent}'s frame; {allowed}")


def _sweep(model, state, muscle, coordinate, flexion: FlexionCoordinate) -> Sweep:
    """The muscle's MTU length and moment arm over our angle of one joint (ours: × sign)."""
    lengths, arms = [], []
    for angle in flexion.grid_deg:
        _set(model, state, coordinate, flexion.sign * np.deg2rad(angle))
        lengths.append(muscle.getLength(state))
        arms.append(flexion.sign * muscle.computeMomentArm(state, coordinate))
    _set(model, state, coordinate, 0.0)
    return Sweep(flexion.joint, np.array(flexion.grid_deg), np.array(lengths), np.array(arms))


def _path_points(opensim, state, muscle) -> tuple[PathPoint, ...]:
    """The muscle's path points at the state (zero angles), the conditional ones left out."""
    points = muscle.getGeometryPath().getPathPointSet()
    out = []
    for i in range(points.getSize()):
        p = points.get(i)
        if p.getConcreteClassName() == "ConditionalPathPoint":
            continue
        frame = p.getParentFrame()
        body = frame.findBaseFrame()
        location = frame.findStationLocationInAnotherFrame(state, p.getLocation(state), body)
        out.append(PathPoint(body.getName(), _vector(location)))
    return tuple(out)


def _muscles(opensim, model, state, coordinates, path: Path,
             on_progress: Callable[[float, str], None] | None) -> dict[str, Muscle]:
    """The FES muscles of both sides with their sweeps; a muscle that crosses a joint it does
    not cross in gait10dof18musc is refused (the FES model would miss that torque)."""
    out = {}
    names = [f"{m}_{s}" for s in SIDES for m in MUSCLE_JOINTS]
    for k, name in enumerate(names):
        m = model.getMuscles().get(name)
        crossed = MUSCLE_JOINTS[name[:-2]]
        sweeps = {}
        for flexion in FLEXION.values():
            sweep = _sweep(model, state, m, coordinates[f"{flexion.coordinate}{name[-2:]}"],
                           flexion)
            largest = float(np.abs(sweep.moment_arm_m).max())
            if flexion.joint in crossed:
                sweeps[flexion.joint] = sweep
            elif largest > CROSSING_TOLERANCE_M:
                raise CommandError(f"{path}: muscle {name} has a moment arm of up to "
                                   f"{1e3 * largest:.1f} mm about the {flexion.joint}; allowed: "
                                   f"it crosses only the {' and '.join(crossed)}, as in "
                                   "gait10dof18musc")
        out[name] = Muscle(name, m.getConcreteClassName(), float(m.getMaxIsometricForce()),
                           float(m.getOptimalFiberLength()), float(m.getTendonSlackLength()),
                           float(m.getPennationAngleAtOptimalFiberLength()),
                           float(m.getMaxContractionVelocity()), sweeps,
                           _path_points(opensim, state, m))
        if on_progress is not None:
            on_progress((k + 1) / len(names), f"sweeping the muscles {k + 1}/{len(names)} {name}")
    return out
