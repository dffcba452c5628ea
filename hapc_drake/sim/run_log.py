"""A run's 100 Hz log: what the simulation (and later the rig) hands to the results writers."""

from dataclasses import dataclass, field

import numpy as np


@dataclass
class RunLog:
    """Time (s, per controller tick) and each logged port's samples (ticks × size)."""

    time: np.ndarray
    signals: dict[str, np.ndarray]
    wall_s: dict[str, float] = field(default_factory=dict)
