"""Gait phase and cycle counting from path progress s (pure functions, one leg)."""

WRAP_FROM = 0.75  # s above this before ...
WRAP_TO = 0.25  # ... and below this after counts as a wrap (cycle end)
REARM_LOW, REARM_HIGH = 0.35, 0.65  # s must pass mid-cycle before the next wrap counts


def leg_phase(s: float, stance_fraction: float) -> int:
    """0 (stance) where s < stance_fraction, else 1 (swing)."""
    return 0 if s < stance_fraction else 1


def detect_wrap(s_prev: float, s: float, armed: bool) -> tuple[bool, bool]:
    """Whether the cycle ended, and the new armed flag, with hysteresis: a wrap is s going
    from above WRAP_FROM to below WRAP_TO while armed; passing mid-cycle re-arms."""
    wrapped = armed and s_prev > WRAP_FROM and s < WRAP_TO
    rearm = REARM_LOW < s < REARM_HIGH
    return wrapped, (armed and not wrapped) or rearm
