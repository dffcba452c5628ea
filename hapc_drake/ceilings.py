"""Stimulation ceilings that no subject file, scenario, override, schedule or flag can raise:
every file is checked against them before anything runs, the controller clamps to them, and
the rig's stimulator driver applies them again as the last line of defence.

Our choice for surface FES of the leg muscles in gait (see the README): a pulse phase of at
most 1000 µs (the pilot's own cap is 800 µs and Table I's saturation at most 700 µs; the
RehaMove3 allows 4095 µs per phase), at most 80 mA, and at most 40 µC of charge per phase,
so the longest pulses only come with moderate currents (1000 µs up to 40 mA, 500 µs at 80 mA).
"""

PULSE_WIDTH_US = 1000.0  # per phase of a biphasic pulse
CURRENT_MA = 80.0
CHARGE_PER_PHASE_UC = 40.0  # µC = mA · µs / 1000


def widest_pulse_us(current_ma: float) -> float:
    """The widest phase allowed at `current_ma`: the pulse-width and the charge ceilings."""
    return min(PULSE_WIDTH_US, 1000.0 * CHARGE_PER_PHASE_UC / current_ma)
