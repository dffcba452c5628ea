"""What an imported model may hold: the plausible ranges of every mass, inertia, length, joint
location and muscle parameter, in one place, and the checks that apply them. `hapc model
import` checks the model OpenSim read (and the folder it would write) with them; loading a
subject's `model:` folder checks its files again (hapc_drake.config.model_folder). A value
outside its range is refused in one line naming the file, the field and what is allowed.

The ranges are generous bounds on a human leg (of a child of 1 m to an adult of 2.3 m and
20 to 250 kg, as the subject file allows), not population statistics: they refuse a lost
decimal point, a zero, a sign or a unit slip, never a plausible person."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from hapc_drake.config.limits import Bound
from hapc_drake.config.typed_yaml import Checker, ConfigError

# Masses. gait10dof18musc's lightest body is the talus (0.1 kg of 75.2 kg, 0.13 %; 0.027 kg
# scaled to 20 kg), its heaviest the torso (34.2 kg, 46 %: 137 kg at 300 kg).
BODY_MASS_KG = Bound(0.01, 150.0, "kg")
TOTAL_MASS_KG = Bound(10.0, 300.0, "kg")  # every body of the model (the subject: 20 to 250 kg)
# Inertias (about the centre of mass): positive definite, principal moments obeying the
# triangle inequality (each at most the sum of the other two: a real mass distribution), each
# at most mass × GYRATION_RADIUS_M² (the torso's radius of gyration is 0.21 m).
GYRATION_RADIUS_M = 1.0
TRIANGLE_TOLERANCE = 1e-6  # relative to the largest moment: rounding, not physics
# Lengths (m). A centre of mass in its body's frame, a joint's location in its parent (the
# hip 0.11 m from the pelvis's origin, the knee 0.40 m and the ankle 0.43 m below the joint
# above: 0.55 m at 2.3 m), a joint's frame in its child, a muscle's path point in its body:
# each coordinate within ±1 m.
OFFSET_M = Bound(-1.0, 1.0, "m")
# The thigh (the knee's |y| in the femur) and the shank (the ankle's |y| in the tibia); their
# ratio to gait10dof18musc's also sizes the H3 links' inertias (by its square), so a collapsed
# segment would give the exoskeleton no inertia.
SEGMENT_LENGTH_M = Bound(0.1, 1.0, "m")
HIP_SPACING_M = Bound(0.02, 0.5, "m")  # the hip centre's |z| in the pelvis (0.0835 m)
# Muscles (gait10dof18musc's FES muscles: 804 to 5000 N, fibres 0.087 to 0.173 m, tendons
# 0.089 to 0.326 m, pennation up to 23°, 10 optimal fibre lengths per second).
MAX_ISOMETRIC_FORCE_N = Bound(1.0, 20000.0, "N")
OPTIMAL_FIBER_LENGTH_M = Bound(0.005, 1.0, "m")
TENDON_SLACK_LENGTH_M = Bound(0.005, 1.0, "m")
PENNATION_RAD = Bound(0.0, math.radians(60.0), "rad (0 to 60°)")
MAX_CONTRACTION_VELOCITY = Bound(1.0, 30.0, "optimal fibre lengths/s")
MTU_LENGTH_M = Bound(0.01, 1.5, "m")  # a muscle-tendon unit's length (0.09 to 0.49 m here)
MOMENT_ARM_M = Bound(-0.2, 0.2, "m")  # about hip or knee (at most 0.06 m here)
SWEEP_ANGLE_DEG = Bound(-180.0, 180.0, "deg")
# The plant's joints (SDF): pin limits within a turn, motors at most the H3's 50 N·m.
JOINT_LIMIT_RAD = Bound(-math.pi, math.pi, "rad")
JOINT_EFFORT_NM = Bound(0.0, 50.0, "N·m (the H3's torque limit)")
# XML nesting: gait10dof18musc nests 12 levels; OpenSim's reader crashes (a stack overflow)
# somewhere below 100 000.
XML_DEPTH_LIMIT = 100

# The muscle parameters: our names (the files') -> OpenSim's property names, and their ranges.
MUSCLE_PARAMETERS = {
    "max_isometric_force_n": ("max_isometric_force", MAX_ISOMETRIC_FORCE_N),
    "optimal_fiber_length_m": ("optimal_fiber_length", OPTIMAL_FIBER_LENGTH_M),
    "tendon_slack_length_m": ("tendon_slack_length", TENDON_SLACK_LENGTH_M),
    "pennation_angle_rad": ("pennation_angle_at_optimal", PENNATION_RAD),
    "max_contraction_velocity_lopt_per_s": ("max_contraction_velocity",
                                            MAX_CONTRACTION_VELOCITY),
}
INERTIA_ORDER = "Ixx, Iyy, Izz, Ixy, Ixz, Iyz"


def _numbers(values) -> list[float] | None:
    """`values` as a list of floats, or None if any is not a number (a bool is not)."""
    out = []
    for v in values:
        if isinstance(v, bool) or not isinstance(v, (int, float, np.floating, np.integer)):
            return None
        try:
            out.append(float(v))
        except OverflowError:  # an integer beyond any float (JSON allows it)
            out.append(math.inf if v > 0 else -math.inf)
    return out


def _is_list(values) -> bool:
    return isinstance(values, (list, tuple, np.ndarray))


def _rounded(values) -> list[float]:
    return [float(f"{v:.4g}") for v in values]


def number(check: Checker, field: str, value, bound: Bound) -> float:
    """`value` a finite number inside `bound`; returns it as a float."""
    numbers = _numbers([value])
    ok = numbers is not None and bound.allows(numbers[0])
    check.require(ok, field, f"a number {bound.text()}", value)
    return numbers[0]


def vector(check: Checker, field: str, values, bound: Bound, size: int = 3) -> np.ndarray:
    """`values` `size` finite numbers, each inside `bound`; returns them."""
    numbers = _numbers(values) if _is_list(values) else None
    shape = f"{size} numbers, each {bound.text()}"
    check.require(numbers is not None and len(numbers) == size, field, shape,
                  values if numbers is None else _rounded(numbers))
    check.require(all(bound.allows(v) for v in numbers), field, shape, _rounded(numbers))
    return np.array(numbers)


def inertia(check: Checker, field: str, values, mass_kg: float) -> np.ndarray:
    """Six numbers Ixx, Iyy, Izz, Ixy, Ixz, Iyz (kg·m², about the centre of mass) of a body of
    `mass_kg`: positive definite, its principal moments obeying the triangle inequality and
    at most mass × GYRATION_RADIUS_M²; returns them."""
    numbers = _numbers(values) if _is_list(values) else None
    check.require(numbers is not None and len(numbers) == 6 and all(map(math.isfinite, numbers)),
                  field, f"6 finite numbers {INERTIA_ORDER} (kg·m²)",
                  values if numbers is None else _rounded(numbers))
    xx, yy, zz, xy, xz, yz = numbers
    moments = np.linalg.eigvalsh(np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]]))
    got = f"principal moments {_rounded(moments)} kg·m²"
    where = f"{check.prefix}.{field}" if check.prefix else field
    if not np.all(np.isfinite(moments)) or moments[0] <= 0:
        raise ConfigError(check.file, where, f"must be positive definite (every principal "
                          f"moment > 0) (got {got})")
    if moments[0] + moments[1] < moments[2] * (1 - TRIANGLE_TOLERANCE):
        raise ConfigError(check.file, where, "must obey the triangle inequality (each "
                          f"principal moment at most the sum of the other two) (got {got})")
    largest = mass_kg * GYRATION_RADIUS_M**2
    if moments[2] > largest:
        raise ConfigError(check.file, where, f"must have principal moments at most mass × "
                          f"({GYRATION_RADIUS_M:g} m)² = {largest:.4g} kg·m² (got {got})")
    return np.array(numbers)


def mass_properties(check: Checker, mass, com, inertia_values, names=("mass", "com",
                                                                       "inertia")) -> None:
    """A body's mass (kg), centre of mass (m, in its frame) and inertia about it (kg·m²)."""
    mass_kg = number(check, names[0], mass, BODY_MASS_KG)
    vector(check, names[1], com, OFFSET_M)
    inertia(check, names[2], inertia_values, mass_kg)


def sweep(check: Checker, field: str, angles_deg, values, bound: Bound,
          angles_field: str | None = None) -> None:
    """A sweep over a joint's angle (deg; the field `angles_field`, default '<field>
    angles'): at least two angles, ascending, each value inside `bound` (the first outside
    is named with its angle)."""
    angles = _numbers(angles_deg) if _is_list(angles_deg) else None
    check.require(angles is not None and len(angles) >= 2
                  and all(SWEEP_ANGLE_DEG.allows(a) for a in angles)
                  and all(b > a for a, b in zip(angles, angles[1:], strict=False)),
                  angles_field or f"{field} angles",
                  f"at least 2 ascending angles, each {SWEEP_ANGLE_DEG.text()}",
                  angles_deg if angles is None else _rounded(angles))
    numbers = _numbers(values) if _is_list(values) else None
    check.require(numbers is not None and len(numbers) == len(angles), field,
                  f"{len(angles)} numbers (one per angle)", values)
    for angle, value in zip(angles, numbers, strict=True):
        if not bound.allows(value):
            where = f"{check.prefix}.{field}" if check.prefix else field
            raise ConfigError(check.file, where, f"must be {bound.text()} at every angle (got "
                              f"{value:.4g} at {angle:g}°)")


def xml_depth_problem(path: Path, limit: int | None = None) -> str | None:
    """Why the XML file at `path` is nested too deeply to hand to a recursive reader, or None
    (also when it is not XML at all: its reader says so)."""
    limit = XML_DEPTH_LIMIT if limit is None else limit
    depth = 0
    try:
        for event, element in ET.iterparse(path, events=("start", "end")):
            if event == "start":
                depth += 1
                if depth > limit:
                    return (f"must be XML nested at most {limit} levels deep (gait10dof18musc: "
                            f"12) (got more than {limit})")
            else:
                depth -= 1
                element.clear()
    except (ET.ParseError, ValueError):
        return None
    return None


def refuse_deep_xml(path: Path, shown: Path | str | None = None) -> None:
    """Raise ConfigError (field '<top>') if the XML at `path` nests more than XML_DEPTH_LIMIT
    levels: OpenSim's and SDFormat's readers recurse, and a pathological file kills them."""
    problem = xml_depth_problem(path)
    if problem is not None:
        raise ConfigError(path if shown is None else shown, "<top>", problem)



def drawn_bodies(side: str) -> tuple[str, ...]:
    """The bodies a muscle's path points may be on: the plant's links the animation draws it
    with (the FES muscles run from the pelvis to the shank)."""
    return ("pelvis", f"femur_{side}", f"tibia_{side}")
