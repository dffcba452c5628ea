"""A run as OpenSim files: motion.mot in gait10dof18musc's coordinates and conventions (open
the model in the OpenSim GUI, load the motion, watch our walker), controls.sto with the
exoskeleton torques and the stimulated muscles' excitation and activation under the model's
muscle names, and on the treadmill external_loads.mot with the ground reactions. Degrees at
this edge, as the GUI expects; the tick tables are SI."""

from pathlib import Path

import numpy as np

from hapc_drake.config.scenario import LoadedScenario
from hapc_drake.config.subject import channel_side
from hapc_drake.laws.activation import excitations
from hapc_drake.results.ticks import Ticks
from hapc_drake.sim.ground_reactions import BODY_STATE, GROUND_REACTIONS

# gait10dof18musc's coordinates, in its order. Our walker's pelvis is held upright and does
# not travel (a treadmill): suspended at the model's default height (0.95 m) with the ankles
# at 0, on the treadmill at its height above the belt with the ankles on their schedule.
COORDINATES = ("pelvis_tilt", "pelvis_tx", "pelvis_ty", "hip_flexion_r", "knee_angle_r",
               "ankle_angle_r", "hip_flexion_l", "knee_angle_l", "ankle_angle_l",
               "lumbar_extension")
PELVIS_HEIGHT_M = 0.95
# Our joints (right hip, right knee, left hip, left knee; flexion positive) → the model's
# coordinates and the sign that takes one to the other: OpenSim's knee angle is −flexion.
JOINT_COORDINATES = (("hip_flexion_r", 1.0), ("knee_angle_r", -1.0),
                     ("hip_flexion_l", 1.0), ("knee_angle_l", -1.0))


def motion_columns(t: Ticks, walking: bool = False) -> dict[str, np.ndarray]:
    """The motion's columns (degrees for rotations, metres for the pelvis translations);
    `walking`: the pelvis height and the ankles from the ticks' body state."""
    n = len(t.time)
    columns = {name: np.zeros(n) for name in COORDINATES}
    columns["pelvis_ty"] = np.full(n, PELVIS_HEIGHT_M)
    for j, (name, sign) in enumerate(JOINT_COORDINATES):
        columns[name] = sign * np.rad2deg(t.q[:, j])
    if walking and t.body is not None:
        columns["pelvis_ty"] = t.body[:, BODY_STATE.index("pelvis_height")].copy()
        columns["ankle_angle_r"], columns["ankle_angle_l"] = np.rad2deg(
            t.body[:, BODY_STATE.ankle]).T
    return columns


FOOT_LATERAL_M = 0.0835  # the hip's lateral offset in gait10dof18musc: where each foot acts


def external_load_columns(t: Ticks) -> dict[str, np.ndarray]:
    """The ground reactions in OpenSim's ExternalLoads convention (ground frame: x forward,
    y up, z right): per foot (prefixes r_, l_) the force on the foot `ground_force_v{x,y,z}`
    (N), its point of application, the centre of pressure, `ground_force_p{x,y,z}` (m), and
    the free torque `ground_torque_{x,y,z}` (N·m, 0: point contacts carry none)."""
    n = len(t.time)
    columns: dict[str, np.ndarray] = {}
    G = GROUND_REACTIONS
    vertical, fore_aft, cop = (t.grf[:, G.vertical], t.grf[:, G.fore_aft], t.grf[:, G.cop])
    for k, (side, lateral) in enumerate((("r", FOOT_LATERAL_M), ("l", -FOOT_LATERAL_M))):
        columns.update({f"{side}_ground_force_vx": fore_aft[:, k],
                        f"{side}_ground_force_vy": vertical[:, k],
                        f"{side}_ground_force_vz": np.zeros(n),
                        f"{side}_ground_force_px": cop[:, k],
                        f"{side}_ground_force_py": np.zeros(n),
                        f"{side}_ground_force_pz": np.full(n, lateral)})
    for side in ("r", "l"):
        columns.update({f"{side}_ground_torque_{a}": np.zeros(n) for a in "xyz"})
    return columns


def model_muscle_name(loaded: LoadedScenario, channel: str) -> str:
    """The gait10dof18musc muscle a channel stimulates, e.g. quadriceps_r → vasti_r."""
    side = "r" if channel_side(channel) == "right" else "l"
    return f"{loaded.subject.muscles[channel].model_muscle}_{side}"


def control_columns(t: Ticks, loaded: LoadedScenario) -> dict[str, np.ndarray]:
    """Exo torques as generalized forces on the model's coordinates (N·m, so the knee's sign
    flips like its angle), then per stimulated muscle its excitation (the commanded pulse
    width above threshold, over the subject's u_sat − u_thr) and the controller's estimate of
    its activation (OpenSim's state name `/forceset/<muscle>/activation`)."""
    columns = {f"exo_{name}": sign * t.exo_torque[:, j]
               for j, (name, sign) in enumerate(JOINT_COORDINATES)}
    for m, channel in enumerate(loaded.scenario.channels):
        muscle = loaded.subject.muscles[channel]
        name = model_muscle_name(loaded, channel)
        columns[name] = excitations(t.pulse_width[:, m], muscle.u_thr_us, muscle.u_sat_us)
        columns[f"/forceset/{name}/activation"] = t.activation[:, m]
    return columns


def write_storage(path: Path, name: str, time: np.ndarray, columns: dict[str, np.ndarray],
                  in_degrees: bool) -> None:
    """An OpenSim Storage file (.mot/.sto: header, endheader, tab-separated columns)."""
    names = list(columns)
    data = np.column_stack([time, *(columns[c] for c in names)])
    with path.open("w", encoding="utf-8") as f:
        f.write(f"{name}\nversion=1\nnRows={len(time)}\nnColumns={len(names) + 1}\n"
                f"inDegrees={'yes' if in_degrees else 'no'}\nendheader\n")
        f.write("\t".join(["time", *names]) + "\n")
        np.savetxt(f, data, fmt="%.8g", delimiter="\t")


def write_opensim_files(out: Path, t: Ticks, loaded: LoadedScenario) -> list[Path]:
    """motion.mot and controls.sto of a run into `out`, and on the treadmill
    external_loads.mot; returns their paths."""
    walking = not loaded.scenario.treadmill.suspended
    motion, controls = out / "motion.mot", out / "controls.sto"
    write_storage(motion, "motion", t.time, motion_columns(t, walking), in_degrees=True)
    write_storage(controls, "controls", t.time, control_columns(t, loaded), in_degrees=False)
    written = [motion, controls]
    if walking and t.grf is not None:
        loads = out / EXTERNAL_LOADS
        write_storage(loads, "external_loads", t.time, external_load_columns(t),
                      in_degrees=False)
        written.append(loads)
    return written


EXTERNAL_LOADS = "external_loads.mot"
