"""The files of a model folder (`hapc model import`'s, or a subject's `model:`) parsed and
checked before anything uses them: the plant's SDF (XML; the bodies and joints the plant needs,
plausible inertial values; then Drake's own parser), the FES muscles and the segments (YAML,
typed: unknown keys, missing fields, wrong types and NaN refused) and the report (strict JSON:
no NaN, no Infinity, no repeated key), every number against its plausible range
(hapc_drake.model_import.plausibility). The first problem raises ConfigError naming the file
and the field."""

import dataclasses as dc
import functools
import json
import logging
import math
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

from hapc_drake.config import model_plausibility as p
from hapc_drake.config.limits import Bound
from hapc_drake.config.model_folder import (
    LEG_CHAIN,
    MODEL_FILES,
    MUSCLE_JOINTS,
    MUSCLES_FILE,
    REPORT_FILE,
    SDF_FILE,
    SEGMENTS_FILE,
    SIDES,
)
from hapc_drake.config.typed_yaml import (
    Checker,
    ConfigError,
    load_typed,
    read_bounded_text,
    short,
)

MAX_FILE_BYTES = 1_000_000  # a model folder's file (model.json, the largest, is ~23 KB)
SDF_SIDE_LINKS = ("femur", "tibia", "foot", "exo_thigh", "exo_shank")
# The plant's joints per side: (name, type, parent, child, axis) with `{s}` the side.
SDF_JOINTS = (("hip_{s}", "revolute", "pelvis", "femur_{s}", (0.0, 0.0, 1.0)),
              ("knee_{s}", "revolute", "femur_{s}", "tibia_{s}", (0.0, 0.0, -1.0)),
              ("ankle_{s}", "revolute", "tibia_{s}", "foot_{s}", (0.0, 0.0, 1.0)),
              ("exo_thigh_weld_{s}", "fixed", "femur_{s}", "exo_thigh_{s}", None),
              ("exo_shank_weld_{s}", "fixed", "tibia_{s}", "exo_shank_{s}", None))
INERTIA_TAGS = ("ixx", "iyy", "izz", "ixy", "ixz", "iyz")
ANGLE = Bound(-math.pi, math.pi, "rad")  # a pose's roll, pitch, yaw
FILE_SIDE = "r"  # muscles.yaml and segments.yaml describe the right leg


def _missing(check: Checker, field: str, what: str) -> ConfigError:
    where = f"{check.prefix}.{field}" if check.prefix else field
    return ConfigError(check.file, where, f"missing; required: {what}")


def _text(file: Path, holds: str) -> str:
    """The file's text: at most MAX_FILE_BYTES, UTF-8, not empty (`holds`: what it must)."""
    text = read_bounded_text(file, MAX_FILE_BYTES, "a model folder's file")
    if not any(line.strip() and not line.lstrip().startswith("#") for line in text.splitlines()):
        raise ConfigError(file, "<top>", f"is empty; it must hold {holds}")
    return text


# --- muscles.yaml ------------------------------------------------------------------------------

@dc.dataclass
class SweepEntry:
    """One joint a muscle crosses: its sweep (our angles, deg; m)."""

    joint: str | None = None
    angles_deg: list[float] | None = None
    mtu_length_m: list[float] | None = None
    moment_arm_m: list[float] | None = None


@dc.dataclass
class PathPointEntry:
    """A point of the muscle's path in its body's frame (m)."""

    body: str | None = None
    location_m: list[float] | None = None


@dc.dataclass
class MuscleEntry:
    """One FES muscle of muscles.yaml (the schema of models/muscles_gait1018.yaml)."""

    max_isometric_force_n: float | None = None
    optimal_fiber_length_m: float | None = None
    tendon_slack_length_m: float | None = None
    pennation_angle_rad: float | None = None
    max_contraction_velocity_lopt_per_s: float | None = None
    joints: list[SweepEntry] | None = None
    path_points: list[PathPointEntry] | None = None


@dc.dataclass
class MusclesFile:
    """muscles.yaml."""

    muscles: dict[str, MuscleEntry] | None = None


def _parameters(check: Checker, values: dict[str, Any]) -> None:
    """The five Hill parameters (our names) inside their ranges."""
    for key, (_, bound) in p.MUSCLE_PARAMETERS.items():
        if values.get(key) is None:
            raise _missing(check, key, f"a number {bound.text()}")
        p.number(check, key, values[key], bound)


def _muscle_names(check: Checker, names, field: str) -> None:
    """Exactly the FES muscles (MUSCLE_JOINTS' names) under `field`."""
    for name in names:
        check.require(name in MUSCLE_JOINTS, f"{field}.{name}",
                      f"one of the FES muscles {', '.join(MUSCLE_JOINTS)}", name)
    for name in MUSCLE_JOINTS:
        if name not in names:
            raise _missing(check, f"{field}.{name}", f"every FES muscle: "
                           f"{', '.join(MUSCLE_JOINTS)}")


def check_muscles(file: Path) -> None:
    """muscles.yaml: the FES muscles, each with its parameters, the sweeps of exactly the
    joints it crosses and its path points."""
    _text(file, "muscles: the FES muscles")  # size, encoding, emptiness first
    data = load_typed(file, MusclesFile)
    check = Checker(file)
    if not data.muscles:
        raise _missing(check, "muscles", f"the FES muscles {', '.join(MUSCLE_JOINTS)}")
    _muscle_names(check, list(data.muscles), "muscles")
    for name, m in data.muscles.items():
        at = check.at(f"muscles.{name}")
        if m is None:
            raise _missing(check, f"muscles.{name}", "its parameters, joints and path_points")
        _parameters(at, dc.asdict(m))
        crossed = MUSCLE_JOINTS[name]
        if m.joints is None:
            raise _missing(at, "joints", f"a sweep of each joint it crosses: {', '.join(crossed)}")
        got = [None if s is None else s.joint for s in m.joints]
        at.require(got == list(crossed), "joints", f"sweeps of {', '.join(crossed)} in that "
                   "order (the joints it crosses)", got)
        for i, s in enumerate(m.joints):
            for key in ("angles_deg", "mtu_length_m", "moment_arm_m"):
                if getattr(s, key) is None:
                    raise _missing(at, f"joints[{i}].{key}", "a list of numbers, one per angle")
            for key, bound in (("mtu_length_m", p.MTU_LENGTH_M),
                               ("moment_arm_m", p.MOMENT_ARM_M)):
                p.sweep(at, f"joints[{i}].{key}", s.angles_deg, getattr(s, key), bound,
                        f"joints[{i}].angles_deg")
        _path_points(at, [None if q is None else dc.asdict(q) for q in m.path_points or []])


def _path_points(check: Checker, points: list) -> None:
    """At least two points, each on a drawn body, each coordinate within OFFSET_M."""
    allowed = p.drawn_bodies(FILE_SIDE)
    check.require(len(points) >= 2, "path_points", "at least 2 points {body, location_m}",
                  len(points))
    for i, point in enumerate(points):
        check.require(isinstance(point, dict), f"path_points[{i}]",
                      "a mapping {body, location_m}", point)
        check.require(point.get("body") in allowed, f"path_points[{i}].body",
                      f"one of {', '.join(allowed)} (the links its drawing follows)",
                      point.get("body"))
        if point.get("location_m") is None:
            raise _missing(check, f"path_points[{i}].location_m", "3 numbers (m)")
        p.vector(check, f"path_points[{i}].location_m", point["location_m"], p.OFFSET_M)


# --- segments.yaml -----------------------------------------------------------------------------

@dc.dataclass
class InertiaEntry:
    """A segment's moments of inertia about its centre of mass (kg·m², its frame's axes)."""

    ixx: float | None = None
    iyy: float | None = None
    izz: float | None = None


@dc.dataclass
class SegmentEntry:
    """One segment of segments.yaml."""

    source_bodies: list[str] | None = None
    mass_kg: float | None = None
    com_m: list[float] | None = None
    com_frame: str = ""
    com_rel_ankle_m: list[float] | None = None
    inertia_kgm2: InertiaEntry | None = None


@dc.dataclass
class SegmentsEntry:
    """The plant's three segments of the right leg."""

    femur: SegmentEntry | None = None
    tibia: SegmentEntry | None = None
    foot: SegmentEntry | None = None


@dc.dataclass
class KneeTravel:
    """The knee centre (the tibia's origin) in the femur over our knee flexion."""

    knee_flexion_deg: list[float] | None = None
    x_m: list[float] | None = None
    y_m: list[float] | None = None


@dc.dataclass
class SegmentJoints:
    """The joint centres of segments.yaml (m)."""

    hip_in_pelvis_m: list[float] | None = None
    knee_in_femur_m: list[float] | None = None
    ankle_in_tibia_m: list[float] | None = None
    knee_tibia_origin_in_femur: KneeTravel | None = None


@dc.dataclass
class SegmentsFile:
    """segments.yaml (the schema of models/segments_gait1018.yaml)."""

    model_total_mass_kg: float | None = None
    segments: SegmentsEntry | None = None
    joints: SegmentJoints | None = None


def check_segments(file: Path) -> None:
    """segments.yaml: the total mass, each segment's mass properties, the joint centres (the
    thigh and shank lengths) and the knee centre's travel."""
    _text(file, "model_total_mass_kg, segments and joints")
    data = load_typed(file, SegmentsFile)
    check = Checker(file)
    if data.model_total_mass_kg is None:
        raise _missing(check, "model_total_mass_kg", f"a number {p.TOTAL_MASS_KG.text()}")
    p.number(check, "model_total_mass_kg", data.model_total_mass_kg, p.TOTAL_MASS_KG)
    if data.segments is None:
        raise _missing(check, "segments", "femur, tibia and foot")
    for name in ("femur", "tibia", "foot"):
        segment = getattr(data.segments, name)
        if segment is None:
            raise _missing(check, f"segments.{name}", "its mass_kg, com_m and inertia_kgm2")
        at = check.at(f"segments.{name}")
        for key, what in (("mass_kg", f"a number {p.BODY_MASS_KG.text()}"),
                          ("com_m", "3 numbers (m)"), ("inertia_kgm2", "{ixx, iyy, izz}")):
            if getattr(segment, key) is None:
                raise _missing(at, key, what)
        moments = [getattr(segment.inertia_kgm2, k) for k in ("ixx", "iyy", "izz")]
        for key, value in zip(("ixx", "iyy", "izz"), moments, strict=True):
            if value is None:
                raise _missing(at, f"inertia_kgm2.{key}", "a number (kg·m²)")
        p.mass_properties(at, segment.mass_kg, segment.com_m, [*moments, 0.0, 0.0, 0.0],
                          ("mass_kg", "com_m", "inertia_kgm2"))
        if segment.com_rel_ankle_m is not None:
            p.vector(at, "com_rel_ankle_m", segment.com_rel_ankle_m, p.OFFSET_M)
    joints = data.joints
    if joints is None:
        raise _missing(check, "joints", "hip_in_pelvis_m, knee_in_femur_m, ankle_in_tibia_m")
    at = check.at("joints")
    for key, axis, what, bound in (("hip_in_pelvis_m", 2, "hip spacing (|z|)", p.HIP_SPACING_M),
                                   ("knee_in_femur_m", 1, "thigh length (|y|)",
                                    p.SEGMENT_LENGTH_M),
                                   ("ankle_in_tibia_m", 1, "shank length (|y|)",
                                    p.SEGMENT_LENGTH_M)):
        if getattr(joints, key) is None:
            raise _missing(at, key, "3 numbers (m)")
        xyz = p.vector(at, key, getattr(joints, key), p.OFFSET_M)
        at.require(bound.allows(abs(xyz[axis])), key, f"a {what} {bound.text()}",
                   abs(float(xyz[axis])))
    travel = joints.knee_tibia_origin_in_femur
    if travel is not None:
        knee = at.at("knee_tibia_origin_in_femur")
        for key in ("knee_flexion_deg", "x_m", "y_m"):
            if getattr(travel, key) is None:
                raise _missing(knee, key, "a list of numbers, one per angle")
        for key in ("x_m", "y_m"):
            p.sweep(knee, key, travel.knee_flexion_deg, getattr(travel, key), p.OFFSET_M,
                    "knee_flexion_deg")


# --- model.json --------------------------------------------------------------------------------

class _NotJson:
    """A constant Python's json reads but JSON does not have (NaN, Infinity, -Infinity)."""

    def __init__(self, text: str):
        self.text = text

    def __repr__(self) -> str:
        return self.text


def _unique(pairs: list[tuple[str, Any]]) -> dict:
    out: dict = {}
    for key, value in pairs:
        if key in out:
            raise ValueError(f"duplicate key {short(key)}")
        out[key] = value
    return out


def _find_not_json(value: Any, path: str, file: Path) -> None:
    """Refuse a NaN or Infinity anywhere in the parsed report, naming its field."""
    stack = [(value, path)]
    while stack:
        value, path = stack.pop()
        if isinstance(value, _NotJson):
            raise ConfigError(file, path or "<top>", f"must be a finite number (got {value}, "
                              "which is not JSON)")
        if isinstance(value, dict):
            stack += [(v, f"{path}.{k}" if path else str(k)) for k, v in value.items()]
        elif isinstance(value, list):
            stack += [(v, f"{path}[{i}]") for i, v in enumerate(value)]


def read_report(file: Path) -> dict:
    """model.json as strict JSON (NaN, Infinity and repeated keys refused), a mapping."""
    text = _text(file, "the report of the import (a JSON mapping)")
    try:
        data = json.loads(text, parse_constant=_NotJson, object_pairs_hook=_unique)
    except json.JSONDecodeError as err:
        raise ConfigError(file, "<top>", f"not valid JSON: {err.msg} (line {err.lineno}, "
                          f"column {err.colno})") from None
    except ValueError as err:  # a repeated key, an integer of thousands of digits
        said = " ".join(str(err).split())[:200]
        raise ConfigError(file, "<top>", f"not valid JSON here: {said}") from None
    except RecursionError:
        raise ConfigError(file, "<top>", "not valid JSON here: nested too deeply") from None
    _find_not_json(data, "", file)
    if not isinstance(data, dict):
        raise ConfigError(file, "<top>", f"must be a mapping (got {short(data)})")
    return data


def _entry(check: Checker, data: dict, key: str, what: str, kind: type = dict) -> Any:
    """data[key], which must be there and be a `kind`."""
    if key not in data:
        raise _missing(check, key, what)
    value = data[key]
    names = {dict: "a mapping", list: "a list", str: "a string"}
    check.require(isinstance(value, kind), key, f"{names[kind]}: {what}", value)
    return value


def _curve(check: Checker, field: str, rows: Any, bound: Bound) -> None:
    """Rows [angle deg, value] of a report's sweep."""
    ok = isinstance(rows, list) and all(isinstance(r, list) and len(r) == 2 for r in rows)
    check.require(ok, field, "a list of [angle deg, value] pairs", rows)
    p.sweep(check, field, [r[0] for r in rows], [r[1] for r in rows], bound)


def check_report(file: Path) -> float:
    """model.json: the bodies' mass properties (the plant's all there) summing to the total
    mass, the joints' locations, the lumped feet and the FES muscles (both sides); returns the
    total mass (kg)."""
    data = read_report(file)
    check = Checker(file)
    _entry(check, data, "source", "file, model_name, sha256, opensim_version")
    if "total_mass_kg" not in data:
        raise _missing(check, "total_mass_kg", f"a number {p.TOTAL_MASS_KG.text()}")
    total = p.number(check, "total_mass_kg", data["total_mass_kg"], p.TOTAL_MASS_KG)
    plant = ["pelvis", *(f"{b}_{s}" for s in SIDES for b in LEG_CHAIN)]
    bodies = _entry(check, data, "bodies", f"every body, the plant's {', '.join(plant)} too")
    for name in plant:
        if name not in bodies:
            raise _missing(check, f"bodies.{name}", "mass_kg, com_m, inertia_kg_m2")
    masses = 0.0
    for name, body in bodies.items():
        at = check.at(f"bodies.{name}")
        _mass_entry(at, body, check, f"bodies.{name}")
        masses += body["mass_kg"]
    check.require(abs(masses - total) <= 1e-6 * total, "total_mass_kg",
                  f"the sum of the bodies' masses, {masses:.6g} kg", total)
    for name, joint in _entry(check, data, "joints", "every joint between two bodies").items():
        at = check.at(f"joints.{name}")
        check.require(isinstance(joint, dict), f"joints.{name}", "a mapping", joint)
        p.vector(at, "location_in_parent_m",
                 _entry(at, joint, "location_in_parent_m", "3 numbers (m)", list), p.OFFSET_M)
        travel = joint.get("child_origin_by_flexion_m", [])
        at.require(isinstance(travel, list), "child_origin_by_flexion_m",
                   "a list of [angle deg, x, y, z m]", travel)
        for i, row in enumerate(travel):
            ok = isinstance(row, list) and len(row) == 4
            at.require(ok, f"child_origin_by_flexion_m[{i}]", "[angle deg, x, y, z m]", row)
            p.number(at, f"child_origin_by_flexion_m[{i}][0]", row[0], p.SWEEP_ANGLE_DEG)
            p.vector(at, f"child_origin_by_flexion_m[{i}][1:]", row[1:], p.OFFSET_M)
    lumped = _entry(check, data, "lumped", "the plant's feet foot_r, foot_l")
    for side in SIDES:
        if f"foot_{side}" not in lumped:
            raise _missing(check, f"lumped.foot_{side}", "mass_kg, com_m, inertia_kg_m2")
        _mass_entry(check.at(f"lumped.foot_{side}"), lumped[f"foot_{side}"], check,
                    f"lumped.foot_{side}")
    muscles = _entry(check, data, "muscles", "the FES muscles of both sides")
    wanted = [f"{m}_{s}" for s in SIDES for m in MUSCLE_JOINTS]
    for name in wanted:
        if name not in muscles:
            raise _missing(check, f"muscles.{name}", f"the FES muscles {', '.join(wanted)}")
    for name, muscle in muscles.items():
        at = check.at(f"muscles.{name}")
        check.require(name in wanted, f"muscles.{name}", f"one of the FES muscles "
                      f"{', '.join(wanted)}", name)
        check.require(isinstance(muscle, dict), f"muscles.{name}", "a mapping", muscle)
        _parameters(at, muscle)
        for key, bound in (("moment_arm_m", p.MOMENT_ARM_M), ("mtu_length_m", p.MTU_LENGTH_M)):
            curves = _entry(at, muscle, key, "{joint: [[angle deg, m], ...]}")
            crossed = list(MUSCLE_JOINTS[name[:-2]])
            at.require(sorted(curves) == sorted(crossed), key, f"curves of {', '.join(crossed)}"
                       " (the joints it crosses)", list(curves))
            for joint, rows in curves.items():
                _curve(at, f"{key}.{joint}", rows, bound)
        points = _entry(at, muscle, "path_points", "[{body, location_m}, ...]", list)
        allowed = p.drawn_bodies(name[-1])
        for i, point in enumerate(points):
            at.require(isinstance(point, dict) and point.get("body") in allowed,
                       f"path_points[{i}].body", f"one of {', '.join(allowed)}",
                       point.get("body") if isinstance(point, dict) else point)
            p.vector(at, f"path_points[{i}].location_m",
                     _entry(at.at(f"path_points[{i}]"), point, "location_m", "3 numbers (m)",
                            list), p.OFFSET_M)
    return total


def _mass_entry(at: Checker, body: Any, check: Checker, field: str) -> None:
    """A report's {mass_kg, com_m, inertia_kg_m2}."""
    check.require(isinstance(body, dict), field, "a mapping {mass_kg, com_m, inertia_kg_m2}",
                  body)
    for key in ("mass_kg", "com_m", "inertia_kg_m2"):
        if key not in body:
            raise _missing(at, key, "mass_kg (kg), com_m (m), inertia_kg_m2 "
                           f"({p.INERTIA_ORDER}, kg·m²)")
    p.mass_properties(at, body["mass_kg"], body["com_m"], body["inertia_kg_m2"],
                      ("mass_kg", "com_m", "inertia_kg_m2"))


# --- leg_h3.sdf --------------------------------------------------------------------------------

def _floats(check: Checker, field: str, element: ET.Element | None, size: int) -> list[float]:
    """The element's text as `size` finite numbers."""
    if element is None:
        raise _missing(check, field, f"{size} numbers")
    words = (element.text or "").split()
    try:
        values = [float(w) for w in words]
    except ValueError:
        values = []
    check.require(len(values) == size and all(map(math.isfinite, values)), field,
                  "a finite number" if size == 1 else f"{size} finite numbers", " ".join(words))
    return values


def _pose(check: Checker, field: str, element: ET.Element | None) -> None:
    """A pose x y z (m, each within OFFSET_M) roll pitch yaw (rad)."""
    values = _floats(check, field, element, 6)
    p.vector(check, f"{field} (x y z)", values[:3], p.OFFSET_M)
    p.vector(check, f"{field} (roll pitch yaw)", values[3:], ANGLE)


def _named(model: ET.Element, tag: str, check: Checker) -> dict[str, ET.Element]:
    out = {}
    for element in model.findall(tag):
        name = element.get("name")
        check.require(name is not None and name not in out, f"{tag}[{name}]",
                      f"a {tag} with a name of its own", name)
        out[name] = element
    return out


def _check_link(check: Checker, link: ET.Element) -> None:
    _pose(check, "pose", link.find("pose"))
    inertial = link.find("inertial")
    if inertial is None:
        raise _missing(check, "inertial", "its mass, centre of mass (pose) and inertia")
    at = check.at("inertial")
    _pose(at, "pose", inertial.find("pose"))
    mass = _floats(at, "mass", inertial.find("mass"), 1)[0]
    p.number(at, "mass", mass, p.BODY_MASS_KG)
    tensor = inertial.find("inertia")
    if tensor is None:
        raise _missing(at, "inertia", ", ".join(INERTIA_TAGS))
    values = [_floats(at, f"inertia.{tag}", tensor.find(tag), 1)[0] for tag in INERTIA_TAGS]
    p.inertia(at, "inertia", values, mass)


def _check_joint(check: Checker, joint: ET.Element, kind: str, parent: str, child: str,
                 axis: tuple[float, ...] | None) -> None:
    check.require(joint.get("type") == kind, "type", short(kind), joint.get("type"))
    for tag, want in (("parent", parent), ("child", child)):
        element = joint.find(tag)
        got = None if element is None else (element.text or "").strip()
        check.require(got == want, tag, short(want), got)
    if axis is None:
        return
    _pose(check, "pose", joint.find("pose"))
    got = _floats(check, "axis.xyz", joint.find("axis/xyz"), 3)
    check.require(got == list(axis), "axis.xyz", " ".join(f"{a:g}" for a in axis)
                  + " (the plant's flexion axis)", " ".join(f"{a:g}" for a in got))
    lower = _floats(check, "axis.limit.lower", joint.find("axis/limit/lower"), 1)[0]
    upper = _floats(check, "axis.limit.upper", joint.find("axis/limit/upper"), 1)[0]
    p.number(check, "axis.limit.lower", lower, p.JOINT_LIMIT_RAD)
    p.number(check, "axis.limit.upper", upper, p.JOINT_LIMIT_RAD)
    check.require(upper > lower, "axis.limit.upper", f"> axis.limit.lower = {lower:g}", upper)
    effort = _floats(check, "axis.limit.effort", joint.find("axis/limit/effort"), 1)[0]
    p.number(check, "axis.limit.effort", effort, p.JOINT_EFFORT_NM)


def check_sdf(file: Path, drake: bool = True) -> None:
    """leg_h3.sdf: XML (not pathologically nested) holding one model with the plant's links
    (each with a plausible mass, centre of mass and inertia) and joints (their types, bodies,
    axes, limits); then, with `drake`, what Drake's parser says of it."""
    text = _text(file, "the plant (SDFormat)")
    problem = p.xml_depth_problem(file)
    if problem is not None:
        raise ConfigError(file, "<top>", problem)
    try:
        root = ET.fromstring(text)
    except ET.ParseError as err:
        raise ConfigError(file, "<top>", f"not valid XML: {err}") from None
    check = Checker(file)
    check.require(root.tag == "sdf", "<top>", "an SDFormat file (<sdf> at the top)",
                  f"<{root.tag}>")
    models = root.findall("model")
    check.require(len(models) == 1, "model", "one <model> (the plant)", len(models))
    model = models[0]
    links = _named(model, "link", check)
    wanted = ["pelvis", *(f"{link}_{s}" for s in SIDES for link in SDF_SIDE_LINKS)]
    for name in wanted:
        if name not in links:
            raise _missing(check, f"link[{name}]", f"the links {', '.join(wanted)}")
    for name, link in links.items():
        check.require(name in wanted, f"link[{name}]", f"one of the plant's links "
                      f"{', '.join(wanted)}", name)
        _check_link(check.at(f"link[{name}]"), link)
    joints = _named(model, "joint", check)
    expected = {j[0].format(s=s): tuple(x.format(s=s) if isinstance(x, str) else x
                                       for x in j[1:]) for s in SIDES for j in SDF_JOINTS}
    for name in expected:
        if name not in joints:
            older = " (this file was written by an older hapc model import: import the model " \
                "again)" if name.startswith("ankle") else ""
            raise _missing(check, f"joint[{name}]", f"the joints {', '.join(expected)}{older}")
    for name, joint in joints.items():
        check.require(name in expected, f"joint[{name}]",
                      f"one of the plant's joints {', '.join(expected)}", name)
        _check_joint(check.at(f"joint[{name}]"), joint, *expected[name])
    if drake:
        _drake_parses(file, text)


def _drake_parses(file: Path, text: str) -> None:
    """Drake's SDFormat parser reads the plant (its warnings held back: the error says it)."""
    from pydrake.multibody.parsing import Parser
    from pydrake.multibody.plant import MultibodyPlant

    logger = logging.getLogger("drake")
    level = logger.level
    logger.setLevel(logging.ERROR + 10)
    try:
        plant = MultibodyPlant(0.0)  # held: the parser does not keep it alive
        Parser(plant).AddModelsFromString(text, "sdf")
    except Exception as err:  # Drake's own message: its first line, shortened
        said = next((x.strip() for x in str(err).splitlines() if x.strip()), type(err).__name__)
        raise ConfigError(file, "<top>", f"Drake cannot read it as the plant: "
                          f"{said[:200]}") from None
    finally:
        logger.setLevel(level)


def check_folder_files(folder: Path, drake: bool = True) -> float:
    """Every file of a model folder checked, in MODEL_FILES order; returns the model's total
    mass (kg, model.json's)."""
    check_sdf(folder / SDF_FILE, drake)
    check_muscles(folder / MUSCLES_FILE)
    check_segments(folder / SEGMENTS_FILE)
    return check_report(folder / REPORT_FILE)


def check_model_folder(folder: Path) -> float:
    """Every file of `folder` parsed and checked before anything uses it (the plant's SDF, the
    muscles, the segments, the report: hapc_drake.config.model_files), once per
    process while its files are unchanged; returns the model's total mass (kg). A problem
    raises ConfigError naming the file and the field."""
    signature = []
    for name in MODEL_FILES:
        stat = (folder / name).stat()
        signature.append((stat.st_ino, stat.st_size, stat.st_mtime_ns))
    return _checked_folder(str(folder), tuple(signature))


@functools.lru_cache(maxsize=32)
def _checked_folder(folder: str, signature: tuple) -> float:
    return check_folder_files(Path(folder))
