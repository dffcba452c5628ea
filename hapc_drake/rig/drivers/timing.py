"""When the drivers act within a controller tick: sensors just before the tick, commands just
after it, so one wall-clock tick reads, computes and commands (the runner advances the
diagram to n·T + ACT_DELAY_S at tick n)."""

ACT_DELAY_S = 0.001  # commands go out this long (diagram time) after the controller's tick


def sense_offset(period_s: float) -> float:
    """Offset of the sensing event: ACT_DELAY_S before each controller tick."""
    return period_s - ACT_DELAY_S
