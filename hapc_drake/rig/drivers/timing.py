"""When the drivers act within a controller tick: sensors just before the tick, commands just
after it, so one wall-clock tick reads, computes and commands (the runner advances the
diagram to n·T + STEP_END_S at tick n)."""

ACT_DELAY_S = 0.001  # commands go out this long (diagram time) after the controller's tick
STEP_END_S = 2 * ACT_DELAY_S
"""Where a tick's step ends (diagram time after the tick): past the commands' event, since
Drake's AdvanceTo(t) leaves an event due exactly at t to the next call (the commands would
then go out a whole tick late)."""


def sense_offset(period_s: float) -> float:
    """Offset of the sensing event: ACT_DELAY_S before each controller tick."""
    return period_s - ACT_DELAY_S
