"""The faults `hapc rig --inject` can inject into a session, and how one is written
(KIND@SECONDS): light, so that parsing the command line does not load the session."""

from __future__ import annotations

import math
from dataclasses import dataclass

INJECTABLE = {
    "electrode": ("stimulator", "electrode error on a channel (electrode:N, default 0)"),
    "stimulator-silence": ("stimulator", "the stimulator stops answering"),
    "stimulator-garbage": ("stimulator", "the stimulator's answers get corrupted"),
    "exo-silence": ("exo", "the exoskeleton stops sending status"),
    "exo-late": ("exo", "the last frame of each status cycle comes 40 ms late"),
    "exo-corrupt": ("exo", "a malformed status frame"),
    "stall": (None, "the loop is held up MS ms before a tick, as by a busy machine (stall:MS@S)"),
}


@dataclass(frozen=True)
class Injection:
    """One fault to inject at a session time (s)."""

    kind: str
    at_s: float
    channel: int = 0  # electrode: the scenario channel
    stall_ms: float = 0.0  # stall: how long the loop is held up

    @classmethod
    def parse(cls, text: str) -> Injection:
        """`KIND@SECONDS`, `electrode:CHANNEL@SECONDS` or `stall:MS@SECONDS`; ValueError naming
        what is allowed."""
        what, sep, when = text.partition("@")
        kind, _, arg = what.partition(":")
        allowed = ", ".join(f"{k}@S" for k in INJECTABLE)
        at = _number(when)
        stall = _number(arg) if kind == "stall" else math.nan
        if not sep or kind not in INJECTABLE or not math.isfinite(at) or at < 0 or (
                arg and kind not in ("electrode", "stall")) or (
                kind == "electrode" and arg and not arg.isdigit()) or (
                kind == "stall" and not 0 < stall <= MAX_STALL_MS):
            raise ValueError(f"--inject {text[:SHOWN_CHARS]}: must be KIND@SECONDS with KIND "
                             f"one of {allowed} (electrode:N@S for channel N, stall:MS@S with "
                             f"0 < MS <= {MAX_STALL_MS:g}) and SECONDS >= 0")
        return cls(kind, at, int(arg) if kind == "electrode" and arg else 0,
                   stall if kind == "stall" else 0.0)


MAX_STALL_MS = 5000.0
SHOWN_CHARS = 80  # of a bad --inject value, in its error


def _number(text: str) -> float:
    """`text` as a float, NaN if it is not one."""
    try:
        return float(text)
    except ValueError:
        return math.nan
