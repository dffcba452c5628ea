"""Numeric command-line flags: every one is read through `number`, which refuses what is not a
finite number inside the flag's range with a message naming the range (argparse then names
the flag)."""

import argparse
import math
from collections.abc import Callable

from hapc_drake.config.limits import Bound
from hapc_drake.config.typed_yaml import short


def number(low: float, high: float, unit: str = "", *, integer: bool = False,
           low_open: bool = False) -> Callable[[str], float]:
    """An argparse `type`: the flag's text as a finite float (or int) in [low, high]
    ((low, high] with `low_open`)."""
    bound = Bound(low, high, unit, low_open=low_open)
    kind = "a whole number" if integer else "a finite number"

    def parse(text: str) -> float:
        try:
            value = int(text) if integer else float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"must be {kind} {bound.text()} (got {short(text)})") from None
        if not (math.isfinite(value) and bound.allows(value)):
            raise argparse.ArgumentTypeError(f"must be {kind} {bound.text()} (got {short(text)})")
        return value

    parse.__name__ = "number"  # argparse names the type in some messages
    return parse


def setting(text: str) -> tuple[str, float]:
    """An argparse `type` for --set: `PATH=VALUE` as (dotted path, number); the value's range is
    the field's, checked with the scenario."""
    path, equals, value = text.partition("=")
    try:
        if not (equals and path.strip()):
            raise ValueError
        return path.strip(), float(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be PATH=NUMBER, e.g. controller.phi_e=0.5 "
                                         f"(got {short(text)})") from None


setting.__name__ = "setting"
