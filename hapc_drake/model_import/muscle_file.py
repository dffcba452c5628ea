"""The FES muscles' file of an imported model (the schema of models/muscles_gait1018.yaml, read by
`hapc_drake.sim.muscle_geometry.load_geometry`): per muscle, its Hill parameters and its
MTU-length and moment-arm sweeps over the joints it crosses."""

from __future__ import annotations

import textwrap

from hapc_drake.config.model_folder import MUSCLE_JOINTS
from hapc_drake.model_import.osim_reader import OsimModel
from hapc_drake.model_import.rounding import significant, sweep_value, yaml_list, yaml_number

SIDE = "r"  # the file has one entry per muscle: the right leg's

PARAMETERS = ("max_isometric_force_n", "optimal_fiber_length_m", "tendon_slack_length_m",
              "pennation_angle_rad", "max_contraction_velocity_lopt_per_s")  # N, m, m, rad, L_opt/s


def header(model: OsimModel) -> list[str]:
    """The comment lines at the head of the file: source, units, signs, how it was swept."""
    src = model.source
    kinds = sorted({m.kind for m in model.muscles.values()})
    return textwrap.wrap(
        f"FES muscles of {src.file} (model {src.model_name}): the right leg's (one entry per "
        "muscle; both legs use it). Written by hapc model import (sha256 "
        f"{src.sha256[:16]}...); do not edit.", 92) + [
        "Units: SI (N, m, kg, s); angles in degrees (angles_deg) or radians (_rad).",
        "The model family: OpenSim's gait10dof18musc by Ajay Seth et al. (based on Delp et al.",
        "1990), github.com/opensim-org/opensim-models, CC BY 3.0.",
        "Sign convention (ours): hip flexion +, knee flexion + (= -OpenSim knee_angle).",
        "Moment arms are OpenSim's computeMomentArm about OUR coordinates (knee: -(OpenSim's));",
        "mtu_length_m is OpenSim's getLength at our angle; r = -dL/dq holds in both conventions.",
        "Positive moment arm = flexor (hip or knee), negative = extensor. Sweeps are sorted",
        "ascending by angle. Each joint's sweep was computed with every other coordinate at 0:",
        "for the biarticular rect_fem and hamstrings the hip sweep has knee = 0 and the knee",
        "sweep has hip = 0.",
        f"Muscle model in the source: {', '.join(kinds)}; max contraction velocity is in",
        "optimal fibre lengths per second.",
        "path_points: the muscle's path at the default pose, each point in its body's frame",
        "(m): the fixed points, the moving points at their coordinate's 0; the conditional",
        "points (on the path in part of a coordinate's range only) are left out. Drawn by",
        "hapc_drake/animation (the bodies' frames are those of leg_h3.sdf).",
    ]


def muscles_text(model: OsimModel) -> str:
    """The muscles file of `model`: the right leg's FES muscles, in MUSCLE_JOINTS order."""
    lines = [("# " + line).rstrip() for line in header(model)] + ["muscles:"]
    for name in MUSCLE_JOINTS:
        m = model.muscles[f"{name}_{SIDE}"]
        lines.append(f"  {name}:")
        lines += [f"    {key}: {yaml_number(significant(getattr(m, key)))}" for key in PARAMETERS]
        lines.append("    joints:")
        for joint, sweep in m.sweeps.items():
            lines += [f"      - joint: {joint}",
                      f"        angles_deg: {yaml_list(sweep.angles_deg)}",
                      f"        mtu_length_m: {yaml_list(map(sweep_value, sweep.mtu_length_m))}",
                      f"        moment_arm_m: {yaml_list(map(sweep_value, sweep.moment_arm_m))}"]
        lines.append("    path_points:")
        lines += [f"      - {{body: {p.body}, location_m: "
                  f"{yaml_list(map(significant, p.location_m))}}}" for p in m.path_points]
    return "\n".join(lines) + "\n"


def left_right_difference(model: OsimModel) -> tuple[float, str]:
    """The largest difference (m) between a left muscle's sweeps and its right twin's, and which
    muscle it is: the file holds the right leg's only, which both legs then use."""
    worst, where = 0.0, ""
    for name in MUSCLE_JOINTS:
        right, left = model.muscles[f"{name}_r"], model.muscles[f"{name}_l"]
        for joint, r in right.sweeps.items():
            l_sweep = left.sweeps[joint]
            gap = max(abs(r.moment_arm_m - l_sweep.moment_arm_m).max(),
                      abs(r.mtu_length_m - l_sweep.mtu_length_m).max())
            if gap > worst:
                worst, where = float(gap), f"{name} at the {joint}"
    return worst, where
