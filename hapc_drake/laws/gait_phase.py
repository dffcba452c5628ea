"""Gait phase and cycle counting from path progress s (pure functions)."""

import numpy as np

from hapc_drake.laws.jit import jit

WRAP_FROM = 0.75  # s above this before ...
WRAP_TO = 0.25  # ... and below this after counts as a wrap (cycle end)
REARM_LOW, REARM_HIGH = 0.35, 0.65  # s must pass mid-cycle before the next wrap counts
# A phase is complete (it may teach the ILC) when the controller saw it from its start: it
# was entered during the run (a wrap for stance, stance → swing for swing), or the run's first
# tick found the leg within this fraction of the cycle after the phase's start.
START_TOLERANCE = 0.02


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
              complete: np.ndarray, s_prev: np.ndarray, armed: np.ndarray,
              entered: np.ndarray) -> None:
    """One tick for every leg, in place: the phase (0 stance, 1 swing), completed cycles and
    whether each phase of the last completed cycle was complete (`complete`, 0/1, phase-major:
    [stance of each leg, swing of each leg]); and the memory: the previous s (< 0: none yet),
    the armed flag (0/1) and which phases of the current cycle were entered (as `complete`)."""
    n = s.shape[0]
    for leg in range(n):
        now = leg_phase(s[leg], stance_fraction)
        if s_prev[leg] < 0:  # the first tick: a phase counts if the leg is at its start
            entered[leg] = 1.0 if s[leg] < START_TOLERANCE else 0.0
            entered[n + leg] = 1.0 if 0.0 <= s[leg] - stance_fraction < START_TOLERANCE else 0.0
            previous = s[leg]
        else:
            previous = s_prev[leg]
        wrapped, rearmed = detect_wrap(previous, s[leg], armed[leg] > 0.5)
        if wrapped:
            complete[leg], complete[n + leg] = entered[leg], entered[n + leg]
            entered[leg], entered[n + leg] = 1.0, 0.0
        if s_prev[leg] >= 0 and phase[leg] < 0.5 and now == 1:
            entered[n + leg] = 1.0
        phase[leg] = now
        cycles[leg] += 1.0 if wrapped else 0.0
        s_prev[leg] = s[leg]
        armed[leg] = 1.0 if rearmed else 0.0
