"""The stimulated muscles as arrays (one entry per channel), from the subject file's entries
(the controller's estimate) or the true muscles' (the simulated subject, possibly different).
Their state step is `hapc_drake.laws.muscle_states`."""

from dataclasses import dataclass

import numpy as np

from hapc_drake import ceilings
from hapc_drake.config.subject import MuscleParams, channel_side
from hapc_drake.ports import JOINT_NAMES


@dataclass(frozen=True)
class MuscleBank:
    """Per-channel parameter arrays (µs, s) and mapping to joints (index into JOINT_NAMES)."""

    channels: tuple[str, ...]
    joint: np.ndarray
    direction: np.ndarray  # +1 flexor, −1 extensor
    u_thr: np.ndarray
    u_sat: np.ndarray
    cap: np.ndarray
    t_fat: np.ndarray
    t_rec: np.ndarray
    t_rise: np.ndarray
    t_fall: np.ndarray
    t_e: np.ndarray
    mu_min: np.ndarray
    beta: np.ndarray

    @classmethod
    def from_params(cls, channels: list[str], params: list[MuscleParams]) -> "MuscleBank":
        """Arrays from the subject's (or the true model's) entries for `channels`."""
        def col(name: str) -> np.ndarray:
            return np.array([getattr(p, name) for p in params], dtype=float)

        joint = [JOINT_NAMES.index(f"{channel_side(c)}_{p.joint}")
                 for c, p in zip(channels, params, strict=True)]
        return cls(
            channels=tuple(channels), joint=np.array(joint, dtype=int),
            direction=np.array([1.0 if p.direction == "flexor" else -1.0 for p in params]),
            u_thr=col("u_thr_us"), u_sat=col("u_sat_us"),
            cap=np.minimum(col("pw_cap_us"), ceilings.PULSE_WIDTH_US),  # files are checked too
            t_fat=col("t_fat_s"), t_rec=col("t_rec_s"), t_rise=col("t_rise_s"),
            t_fall=col("t_fall_s"), t_e=col("t_e_s"), mu_min=col("mu_min"), beta=col("beta"),
        )

    @property
    def size(self) -> int:
        """Number of channels."""
        return len(self.channels)
