"""The port contract between the controller and a station (simulated or rig), and the joints,
legs and phases everyone shares (DESIGN.md, "Port contract"; SI units, angles in rad).

Joint order everywhere: right_hip, right_knee, left_hip, left_knee (the H3 bus order, ankles
dropped); hip and knee flexion positive. Per-joint-and-phase arrays (K, the ILC sums) are
flattened phase-major: [stance × 4 joints, swing × 4 joints]."""

from dataclasses import dataclass

import numpy as np

JOINT_NAMES = ("right_hip", "right_knee", "left_hip", "left_knee")
LEGS = ("right", "left")
PHASES = ("stance", "swing")
N_JOINTS = len(JOINT_NAMES)
N_LEGS = len(LEGS)
LEG_OF_JOINT = np.array([0, 0, 1, 1])
JOINTS_OF_LEG = (np.array([0, 1]), np.array([2, 3]))
JOINT_PHASE_SIZE = len(PHASES) * N_JOINTS


def joint_phase_entry(phase: int, joint: int) -> int:
    """Flat index of (phase, joint) in a per-joint-and-phase array (phase-major)."""
    return phase * N_JOINTS + joint


def joint_phase_index(leg_phase: np.ndarray) -> np.ndarray:
    """Flat index into a per-joint-and-phase array for each joint, given the legs' phases."""
    return joint_phase_entry(leg_phase[LEG_OF_JOINT].astype(int), np.arange(N_JOINTS))


# Station ports (name: size; "k" = one entry per stimulation channel). Both stations export
# exactly these, so the controller cannot tell them apart.
STATION_INPUTS = {"exo.torque": N_JOINTS, "fes.pulse_width": "k"}
STATION_OUTPUTS = {"joint.position": N_JOINTS, "joint.velocity": N_JOINTS,
                   "exo.torque_measured": N_JOINTS, "fes.delivered": "k",
                   "station.fault": "abstract"}


@dataclass(frozen=True)
class StationFault:
    """The station's latest fault (abstract port station.fault); code "none" when healthy.

    `channel` is the stimulation channel of an electrode error (or the offending element of a
    non-finite signal), else None. The codes are listed in hapc_drake.rig.safety.
    """

    code: str = "none"
    message: str = ""
    time_s: float = 0.0
    channel: int | None = None
