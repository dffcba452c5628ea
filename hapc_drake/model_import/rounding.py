"""How the imported numbers are written: the model's own values to 10 significant digits, the
sweeps OpenSim computes to 0.1 µm, and YAML floats that every YAML loader reads as floats."""

from __future__ import annotations

SIGNIFICANT = 10
SWEEP_DECIMALS = 7  # m: 0.1 µm, far below what moment arms and MTU lengths are known to


def significant(x: float, digits: int = SIGNIFICANT) -> float:
    """`x` rounded to `digits` significant digits (no negative zero)."""
    return float(f"{float(x):.{digits}g}") + 0.0


def sweep_value(x: float) -> float:
    """A moment arm or MTU length (m) rounded to SWEEP_DECIMALS decimals (no negative zero)."""
    return round(float(x), SWEEP_DECIMALS) + 0.0


def yaml_number(x: float) -> str:
    """`x` as a YAML float that YAML 1.1 and 1.2 loaders both read as a float: always with a
    '.', never an exponent."""
    text = repr(float(x))
    if "e" in text or "E" in text:
        text = f"{float(x):.{SIGNIFICANT + 6}f}".rstrip("0")
    if "." not in text:
        text += ".0"
    return text + "0" if text.endswith(".") else text


def yaml_list(values) -> str:
    """A flow list of YAML floats."""
    return "[" + ", ".join(yaml_number(v) for v in values) + "]"
