"""The isometric identification protocol of the paper (§III-C) as a stimulation schedule.

A recruitment staircase (50 µs steps up to 800 µs, 4 s on, 20 s rest) finds u_thr and u_sat;
a fatigue test (180 s continuous at the saturation pulse width) and a recovery test (2 min of
1 s probe pulses every 11 s: 10 s rest, 1 s on) expose the fatigue and recovery dynamics.
The schedule is sampled at the controller rate so that the rig's stimulator driver can play it
tick by tick and a recording is the same table plus the measured force.
"""

import csv
import dataclasses as dc
from pathlib import Path

import numpy as np

from hapc_drake import ceilings

STAIRCASE, FATIGUE, RECOVERY, REST = "staircase", "fatigue", "recovery", "rest"


@dc.dataclass(frozen=True)
class ProtocolSpec:
    """Timing and pulse widths of the protocol (µs, s, Hz); defaults follow §III-C."""

    baseline_s: float = 5.0         # rest before the first step: force offset, relaxed muscle
    step_us: float = 50.0           # staircase increment and first step
    max_us: float = 800.0           # last staircase step
    step_on_s: float = 4.0
    step_rest_s: float = 20.0
    saturation_us: float = 800.0    # fatigue-test and recovery-probe pulse width
    fatigue_s: float = 180.0
    recovery_s: float = 120.0
    probe_on_s: float = 1.0
    probe_rest_s: float = 10.0      # rest before each probe (the first comes 10 s after fatigue)
    rate_hz: float = 100.0

    def check(self) -> None:
        """Raise ValueError naming the first setting that makes no schedule."""
        positive = ("step_us", "max_us", "step_on_s", "step_rest_s", "saturation_us",
                    "fatigue_s", "recovery_s", "probe_on_s", "probe_rest_s", "rate_hz")
        for name in positive:
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0 (got {getattr(self, name)})")
        if self.baseline_s < 0:
            raise ValueError(f"baseline_s must be >= 0 (got {self.baseline_s})")
        if self.max_us < self.step_us:
            raise ValueError(f"max_us must be >= step_us = {self.step_us} (got {self.max_us})")
        if max(self.max_us, self.saturation_us) > ceilings.PULSE_WIDTH_US:
            raise ValueError(f"pulse widths must be <= {ceilings.PULSE_WIDTH_US:g} µs (the "
                             "stimulation ceiling)")
        if self.probe_on_s + self.probe_rest_s > self.recovery_s:
            raise ValueError("recovery_s must hold at least one probe (rest + pulse)")


@dc.dataclass(frozen=True)
class Schedule:
    """Pulse width (µs) held from each `time_s` (s) for one sample, and the segment name."""

    time_s: np.ndarray
    pulse_width_us: np.ndarray
    segment: np.ndarray  # str per sample: staircase / fatigue / recovery

    @property
    def duration_s(self) -> float:
        """Length of the schedule (end of the last sample)."""
        dt = self.time_s[1] - self.time_s[0] if len(self.time_s) > 1 else 0.0
        return float(self.time_s[-1] + dt) if len(self.time_s) else 0.0


def blocks(spec: ProtocolSpec) -> list[tuple[str, float, float]]:
    """The protocol as (segment, duration s, pulse width µs) blocks, rests included."""
    spec.check()
    out: list[tuple[str, float, float]] = []
    if spec.baseline_s > 0:
        out.append((STAIRCASE, spec.baseline_s, 0.0))
    n_steps = int(np.floor(spec.max_us / spec.step_us + 1e-9))
    for i in range(1, n_steps + 1):
        out.append((STAIRCASE, spec.step_on_s, i * spec.step_us))
        out.append((STAIRCASE, spec.step_rest_s, 0.0))
    out.append((FATIGUE, spec.fatigue_s, spec.saturation_us))
    left = spec.recovery_s
    while left >= spec.probe_rest_s + spec.probe_on_s - 1e-9:
        out.append((RECOVERY, spec.probe_rest_s, 0.0))
        out.append((RECOVERY, spec.probe_on_s, spec.saturation_us))
        left -= spec.probe_rest_s + spec.probe_on_s
    if left > 1e-9:
        out.append((RECOVERY, left, 0.0))
    return out


def make_schedule(spec: ProtocolSpec | None = None) -> Schedule:
    """The protocol sampled at `spec.rate_hz` (default: §III-C at 100 Hz, 689 s)."""
    spec = spec or ProtocolSpec()
    dt = 1.0 / spec.rate_hz
    pw, seg = [], []
    for name, duration, width in blocks(spec):
        n = int(round(duration / dt))
        pw.append(np.full(n, width))
        seg.append(np.full(n, name, dtype=object))
    pulse = np.concatenate(pw)
    return Schedule(time_s=np.arange(len(pulse)) * dt, pulse_width_us=pulse,
                    segment=np.concatenate(seg))


def write_schedule(schedule: Schedule, file: Path) -> None:
    """CSV with columns time (s), pulse_width (µs), segment; one row per sample."""
    with Path(file).open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["time", "pulse_width", "segment"])
        for t, p, s in zip(schedule.time_s, schedule.pulse_width_us, schedule.segment,
                           strict=True):
            w.writerow([f"{t:.4f}", f"{p:g}", s])
