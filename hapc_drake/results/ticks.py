"""The per-tick table every result is made from (simulation logs or a rig session's
ticks.csv), in SI units."""

from dataclasses import dataclass, field

import numpy as np


@dataclass
class Ticks:
    """Per-controller-tick signals. Loggers publish after each tick's update, so row k of a
    logged state is what the agents computed at tick t_k; the first logged row (the state
    before any tick) is dropped. Joint angles are the ones the controller saw (q_ref − ε)."""

    time: np.ndarray  # s
    q: np.ndarray  # rad (ticks × 4)
    q_ref: np.ndarray
    err: np.ndarray
    exo_torque: np.ndarray  # N·m commanded
    pulse_width: np.ndarray  # µs commanded (ticks × k)
    activation: np.ndarray  # controller estimate
    fitness: np.ndarray  # controller estimate μ
    true_fitness: np.ndarray  # simulated subject's μ
    gamma: np.ndarray  # (ticks × 2 × k) [stance, swing]
    stiffness: np.ndarray  # (ticks × 8) [stance × 4 joints, swing × 4 joints]
    rms_exo: np.ndarray  # (ticks × 8) last closed cycle
    rms_fes: np.ndarray  # (ticks × 8)
    r_fesb: np.ndarray  # rad
    phase: np.ndarray  # (ticks × 2) 0 stance, 1 swing
    cycle: np.ndarray  # (ticks × 2) completed cycles
    complete: np.ndarray  # (ticks × 2 phases × 2 legs) 1 if that phase of the last cycle was
    # complete (taught the ILC)
    behaviour: np.ndarray  # human behaviour index per tick
    # The simulated subject's physics (None where unknown: a rig session):
    human_torque: np.ndarray | None = field(default=None)  # N·m per joint, flexion +
    fes_torque: np.ndarray | None = field(default=None)  # N·m per joint, flexion +
    grf: np.ndarray | None = field(default=None)  # on the feet: vertical r, l; fore-aft r, l
    # (N); the centres of pressure' fore-aft place r, l (m)
    body: np.ndarray | None = field(default=None)  # pelvis height (m), ankles r, l (rad)
    q_intended: np.ndarray | None = field(default=None)  # rad (ticks × 4): the patient's own
    # intended trajectory
