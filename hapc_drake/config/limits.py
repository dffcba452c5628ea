"""Plain-Python limits shared by the files and the command line (no Drake import, so that
`hapc --help` stays fast): a field's plausible range, and how long a simulation may be."""

import dataclasses
import math

MAX_SIMULATED_S = 3600.0  # a simulation's logs are held in memory: ~0.3 GB per simulated hour


@dataclasses.dataclass(frozen=True)
class Bound:
    """A field's plausible range (each element's, for a list), its unit for the messages."""

    low: float
    high: float
    unit: str = ""
    low_open: bool = False
    high_open: bool = False

    def allows(self, value: float) -> bool:
        """Finite and inside the range."""
        if not math.isfinite(value):
            return False
        above = value > self.low if self.low_open else value >= self.low
        below = value < self.high if self.high_open else value <= self.high
        return above and below

    def text(self) -> str:
        """E.g. 'in (0, 3600] s'."""
        unit = f" {self.unit}" if self.unit else ""
        low, high = (str(v) if isinstance(v, int) else f"{v:g}" for v in (self.low, self.high))
        return (f"in {'(' if self.low_open else '['}{low}, {high}"
                f"{')' if self.high_open else ']'}{unit}")
