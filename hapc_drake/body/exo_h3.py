"""The Technaid Exo-H3's facts, the exoskeleton's own whatever drives it: its joints' ranges and
the clamp on its torque set-point. The model's pins (model_import.sdf_writer), the simulated
station's clamp (sim.station) and the rig's safety limits (rig.safety) all take them from here.
Source: Technaid's Exo-H3 documentation and LGPL ROS driver, as summarised in protocols.md
("Technaid Exo-H3 — CAN bus"). Joint order is the station's (hapc_drake.ports): right_hip,
right_knee, left_hip, left_knee; flexion positive."""

import numpy as np

H3_TORQUE_LIMIT_NM = 50.0
"""Exo-H3 torque set-point clamp, ±50 N·m (protocols.md: "the torque set-point is clamped to
±50 N·m"; net torque 35 N·m, peak 152 N·m)."""
H3_JOINT_RANGES_RAD = np.deg2rad(
    np.array([[-30.0, 105.0], [-5.0, 105.0], [-30.0, 105.0], [-5.0, 105.0]])
)
"""(lower, upper) range per joint in bus order right_hip, right_knee, left_hip, left_knee
(protocols.md: hip 105° flexion / 30° extension, knee 105° / 5°)."""
