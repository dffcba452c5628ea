"""A run as OpenSim files: motion.mot in gait10dof18musc's coordinates and conventions (open
the model in the OpenSim GUI, load the motion, watch our walker) and controls.sto with the
exoskeleton torques and the stimulated muscles' excitation and activation under the model's
muscle names. Degrees at this edge, as the GUI expects; the tick tables are SI."""

from pathlib import Path

import numpy as np

from hapc_drake.config.scenario import LoadedScenario
from hapc_drake.config.subject import channel_side
from hapc_drake.laws.activation import excitations
from hapc_drake.results.ticks import Ticks

# gait10dof18musc's coordinates, in its order. Our walker's pelvis is held upright at the
# model's default height (0.95 m) and does not travel (a treadmill); ankles and lumbar at 0.
COORDINATES = ("pelvis_tilt", "pelvis_tx", "pelvis_ty", "hip_flexion_r", "knee_angle_r",
               "ankle_angle_r", "hip_flexion_l", "knee_angle_l", "ankle_angle_l",
               "lumbar_extension")
PELVIS_HEIGHT_M = 0.95
# Our joints (right hip, right knee, left hip, left knee; flexion positive) → the model's
# coordinates and the sign that takes one to the other: OpenSim's knee angle is −flexion.
JOINT_COORDINATES = (("hip_flexion_r", 1.0), ("knee_angle_r", -1.0),
                     ("hip_flexion_l", 1.0), ("knee_angle_l", -1.0))


def motion_columns(t: Ticks) -> dict[str, np.ndarray]:
    """The motion's columns (degrees for rotations, metres for the pelvis translations)."""
    n = len(t.time)
    columns = {name: np.zeros(n) for name in COORDINATES}
    columns["pelvis_ty"] = np.full(n, PELVIS_HEIGHT_M)
    for j, (name, sign) in enumerate(JOINT_COORDINATES):
        columns[name] = sign * np.rad2deg(t.q[:, j])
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
    """motion.mot and controls.sto of a run into `out`; returns their paths."""
    motion, controls = out / "motion.mot", out / "controls.sto"
    write_storage(motion, "motion", t.time, motion_columns(t), in_degrees=True)
    write_storage(controls, "controls", t.time, control_columns(t, loaded), in_degrees=False)
    return [motion, controls]
