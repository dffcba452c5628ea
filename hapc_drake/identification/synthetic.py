"""Synthetic recordings: the protocol played through the forward model with known parameters
and Gaussian sensor noise, so anyone can check that the fit recovers them."""

from __future__ import annotations

import numpy as np

from hapc_drake.config.subject import MuscleParams
from hapc_drake.identification.model import simulate, theta_from
from hapc_drake.identification.protocol import ProtocolSpec, Schedule, make_schedule
from hapc_drake.identification.recording import Recording, RecordingError


def synthetic_recording(muscle: MuscleParams, f_max_n: float = 400.0, noise_n: float = 5.0,
                        seed: int = 0, schedule: Schedule | Recording | None = None,
                        offset_n: float = 0.0, stim_frequency_hz: float = 25.0,
                        file: str = "<synthetic>") -> Recording:
    """A recording of `muscle` (its u_thr, u_sat, T_*, μ_min, β) under `schedule` (default:
    the §III-C protocol at 100 Hz, or a schedule file read with `read_recording(...,
    require_force=False)`, uniformly sampled): force = offset + F_max·a·μ + N(0, noise_n²)."""
    if f_max_n <= 0 or noise_n < 0:
        raise ValueError(f"need f_max_n > 0 and noise_n >= 0 (got {f_max_n}, {noise_n})")
    schedule = schedule if schedule is not None else make_schedule(ProtocolSpec())
    t = np.asarray(schedule.time_s, dtype=float)
    steps = np.diff(t)
    dt = float(np.median(steps))
    if np.any(np.abs(steps - dt) > 1e-6 * dt):
        i = int(np.argmax(np.abs(steps - dt))) + 1
        raise RecordingError(getattr(schedule, "file", "<schedule>"), "time",
                             f"the schedule must be uniformly sampled (step {steps[i - 1]:g} s "
                             f"here, {dt:g} s elsewhere)", i + 1)
    clean = simulate(theta_from(muscle, f_max_n, offset_n), schedule.pulse_width_us, dt,
                     stim_frequency_hz).force_n
    noise = np.random.default_rng(seed).normal(0.0, noise_n, size=len(t)) if noise_n else 0.0
    return Recording(file, t, np.asarray(schedule.pulse_width_us, dtype=float), clean + noise,
                     np.arange(len(t)) + 2)


# A shorter protocol (100 µs steps, 12 s rests, 120 s fatigue, 66 s recovery; 50 Hz, 319 s)
# with the same three tests: for the test suite and quick demonstrations, not for sessions.
QUICK_SPEC = ProtocolSpec(step_us=100.0, step_rest_s=12.0, fatigue_s=120.0, recovery_s=66.0,
                          rate_hz=50.0)
