"""Gait phase and cycle counting from path progress s (pure functions)."""

import numpy as np

from hapc_drake.laws.jit import jit

WRAP_FROM = 0.75  # s above this before ...
WRAP_TO = 0.25  # ... and below this after counts as a wrap (cycle end)
REARM_LOW, REARM_HIGH = 0.35, 0.65  # s must pass mid-cycle before the next wrap counts


@jit
def leg_phase(s: float, stance_fraction: float) -> int:
    """0 (stance) where s < stance_fraction, else 1 (swing)."""
    return 0 if s < stance_fraction else 1


@jit
def detect_wrap(s_prev: float, s: float, armed: bool) -> tuple[bool, bool]:
    """Whether the cycle ended, and the new armed flag, with hysteresis: a wrap is s going
    from above WRAP_FROM to below WRAP_TO while armed; passing mid-cycle re-arms."""
    wrapped = armed and s_prev > WRAP_FROM and s < WRAP_TO
    rearm = REARM_LOW < s < REARM_HIGH
    return wrapped, (armed and not wrapped) or rearm


@jit
def gait_step(s: np.ndarray, stance_fraction: float, phase: np.ndarray, cycles: np.ndarray,
              s_prev: np.ndarray, armed: np.ndarray) -> None:
    """One tick for every leg, in place: the phase (0 stance, 1 swing) and completed cycles
    per leg, and the memory of the previous s (< 0: none yet) and the armed flag (0/1)."""
    for leg in range(s.shape[0]):
        previous = s[leg] if s_prev[leg] < 0 else s_prev[leg]
        wrapped, rearmed = detect_wrap(previous, s[leg], armed[leg] > 0.5)
        phase[leg] = leg_phase(s[leg], stance_fraction)
        cycles[leg] += 1.0 if wrapped else 0.0
        s_prev[leg] = s[leg]
        armed[leg] = 1.0 if rearmed else 0.0
