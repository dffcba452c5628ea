"""Vector layouts shared by the controller's agents (index constants, no logic).

Joints follow JOINT_NAMES (right_hip, right_knee, left_hip, left_knee); legs (right, left).
Per-joint-and-phase arrays are flattened phase-major: [stance × 4 joints, swing × 4 joints].
"""

import numpy as np

N_JOINTS = 4
N_LEGS = 2
PHASES = ("stance", "swing")
LEG_OF_JOINT = np.array([0, 0, 1, 1])
JOINTS_OF_LEG = (np.array([0, 1]), np.array([2, 3]))

# PathTracker "tracking" output.
REF = slice(0, 4)  # reference point q_ref (rad)
ERR = slice(4, 8)  # path error ε = q_ref − q_act (rad)
PROGRESS = slice(8, 10)  # s per leg in [0, 1)
SEGMENT = slice(10, 12)  # segment of the reference point (in tracking.log: the search anchor)
TRACKING_SIZE = 12

# GaitFSM "gait" output.
PHASE = slice(0, 2)  # 0 stance, 1 swing per leg
CYCLE = slice(2, 4)  # completed cycles per leg
GAIT_SIZE = 4

JOINT_PHASE_SIZE = 2 * N_JOINTS


def joint_phase_index(leg_phase: np.ndarray) -> np.ndarray:
    """Flat index into a per-joint-and-phase array for each joint, given the legs' phases."""
    return leg_phase[LEG_OF_JOINT].astype(int) * N_JOINTS + np.arange(N_JOINTS)

