"""The controller variants of the comparison (paper §III): which actuators act and which laws
adapt. A variant is configuration of the one controller Diagram, not code."""

from dataclasses import dataclass


@dataclass(frozen=True)
class Variant:
    """Which actuators act and which laws adapt (a variant is configuration, not code)."""

    fes: bool
    exo: bool
    adapt_fes: bool
    adapt_exo: bool
    adapt_band: bool


VARIANT_FLAGS = {
    "HAPC": Variant(fes=True, exo=True, adapt_fes=True, adapt_exo=True, adapt_band=True),
    "HPC": Variant(fes=True, exo=True, adapt_fes=False, adapt_exo=False, adapt_band=False),
    # The single-actuator baselines are plain path controllers (Duschau-Wicke et al. 2010):
    # fixed gains; adaptation is what the paper adds in HAPC.
    "EPC": Variant(fes=False, exo=True, adapt_fes=False, adapt_exo=False, adapt_band=False),
    "FPC": Variant(fes=True, exo=False, adapt_fes=False, adapt_exo=False, adapt_band=False),
}
