"""Per-joint, per-phase error accumulation over a gait cycle and the cycle-end RMS, shared by
the FES and exoskeleton controllers (the arrays live in their Drake state)."""

import numpy as np

from hapc_drake.laws.ilc import phase_rms
from hapc_drake.laws.jit import jit
from hapc_drake.ports import (
    JOINT_PHASE_SIZE,
    LEG_OF_JOINT,
    N_JOINTS,
    N_LEGS,
    PHASES,
    joint_phase_index,
)

# ACCUMULATOR_INDEX[phase_right, phase_left]: flat index of each joint's (phase, joint) entry.
ACCUMULATOR_INDEX = np.array([[joint_phase_index(np.array([pr, pl])) for pl in (0, 1)]
                              for pr in (0, 1)])
LEG_MASK = [np.tile(leg == LEG_OF_JOINT, 2) for leg in range(N_LEGS)]
# COMPLETE_OF_ENTRY[e]: index into the gait FSM's `complete` flags (phase-major, per leg) of
# the (phase, joint) entry e.
COMPLETE_OF_ENTRY = np.array([p * N_LEGS + LEG_OF_JOINT[j] for p in range(len(PHASES))
                              for j in range(N_JOINTS)])


@jit
def accumulate(sum_sq: np.ndarray, count: np.ndarray, values: np.ndarray,
               phase_right: int, phase_left: int, index: np.ndarray = ACCUMULATOR_INDEX) -> None:
    """Add this tick's per-joint values to the sums of the phase each joint's leg is in."""
    for j in range(values.shape[0]):
        e = index[phase_right, phase_left, j]
        sum_sq[e] += values[j] * values[j]
        count[e] += 1.0


def legs_that_ended(cycles: np.ndarray, seen: np.ndarray) -> list[bool]:
    """Per leg, whether the gait FSM counted a cycle end since the controller last looked."""
    return [cycles[0] > seen[0], cycles[1] > seen[1]]


def close_cycles(sum_sq: np.ndarray, count: np.ndarray, ended: list[bool],
                 complete: np.ndarray, normaliser: float
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For the legs whose cycle ended: normalised RMS per (phase, joint), the mask of entries
    that belong to those legs, and the mask of those to learn from: with samples, of a phase
    the gait FSM saw from its start (`complete`, GAIT.complete). Resets those legs' sums."""
    closed = np.zeros(JOINT_PHASE_SIZE, dtype=bool)
    for leg, done in enumerate(ended):
        if done:
            closed |= LEG_MASK[leg]
    rms = np.where(closed, phase_rms(sum_sq, count, normaliser), 0.0)
    learn = closed & (count > 0) & (complete[COMPLETE_OF_ENTRY] > 0.5)
    sum_sq[closed] = 0.0
    count[closed] = 0.0
    return rms, closed, learn


@jit
def cycle_ended(cycles: np.ndarray, seen: np.ndarray) -> bool:
    """Whether the gait FSM counted a cycle end of either leg since `seen` (the controllers'
    compiled ticks check it first and leave the cycle-end step to their caller)."""
    return cycles[0] > seen[0] or cycles[1] > seen[1]


def close_ended_cycles(cycles: np.ndarray, seen: np.ndarray, sum_sq: np.ndarray,
                       count: np.ndarray, complete: np.ndarray, normaliser: float,
                       rms_tel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The cycle-end step both ILC controllers share, once `cycle_ended`: close the legs'
    cycles that ended (`close_cycles`), report their RMS in `rms_tel` and remember the
    counts; returns (rms, entries to learn from)."""
    ended = legs_that_ended(cycles, seen)
    rms, closed, learn = close_cycles(sum_sq, count, ended, complete, normaliser)
    rms_tel[closed] = rms[closed]
    seen[:] = cycles
    return rms, learn

