"""From a checked recording to what the fit works on: the uniform model grid (pulse width held,
force averaged per bin), the relaxed samples, the sensor noise, and the staircase's u_thr and
u_sat (stage 1 of the identification)."""

from __future__ import annotations

import dataclasses as dc

import numpy as np

from hapc_drake.identification.recording import Recording, RecordingError, Segments, find_segments

MAX_RATE_HZ = 100.0  # model grid: the rig's rate; faster recordings are averaged down to it
REST_SETTLE_S = 3.0  # rest samples this long after a stimulation count as relaxed (baseline)


@dc.dataclass(frozen=True)
class FitData:
    """The recording on the model's uniform grid: pulse width held per sample (µs) and the
    mean measured force in each sample's bin (N); `mask` marks bins that hold a measurement."""

    file: str
    time_s: np.ndarray
    pulse_width_us: np.ndarray
    force_n: np.ndarray
    mask: np.ndarray
    dt_s: float
    segments: Segments
    rest: np.ndarray          # grid samples at rest (relaxed muscle)


def prepare(rec: Recording, rate_hz: float | None = None) -> FitData:
    """Resample a checked recording onto a uniform grid at rate_hz (default: the recording's
    own rate, at most MAX_RATE_HZ) — pulse width zero-order hold, force averaged per bin —
    and find its test segments."""
    if rec.force_n is None:
        raise RecordingError(rec.file, "force", "missing: a schedule is not a recording")
    segments = find_segments(rec)
    if rate_hz is None:
        rate_hz = min(MAX_RATE_HZ, 1.0 / float(np.median(np.diff(rec.time_s))))
    dt = 1.0 / rate_hz
    t0 = float(rec.time_s[0])
    n = int(np.floor((rec.time_s[-1] - t0) / dt + 1e-9)) + 1
    t = t0 + np.arange(n) * dt
    held = np.clip(np.searchsorted(rec.time_s, t + 1e-6 * dt, side="right") - 1, 0, len(rec) - 1)
    pw = rec.pulse_width_us[held]
    bins = np.clip(np.rint((rec.time_s - t0) / dt).astype(int), 0, n - 1)
    count = np.bincount(bins, minlength=n)
    total = np.bincount(bins, weights=rec.force_n, minlength=n)
    mask = count > 0
    force = np.where(mask, total / np.maximum(count, 1), np.nan)
    # Relaxed: off, and REST_SETTLE_S after the last stimulation (or before the first).
    on = pw > 0
    last_on = np.where(on, t, -np.inf)
    last_on = np.maximum.accumulate(last_on)
    rest = ~on & (t - last_on >= REST_SETTLE_S) & mask
    return FitData(rec.file, t, pw, force, mask, dt, segments, rest)


def noise_std(data: FitData) -> float:
    """Sensor noise σ (N) from the first differences of the force at rest (robust MAD)."""
    idx = np.flatnonzero(data.rest)
    pairs = idx[:-1][np.diff(idx) == 1]
    if len(pairs) < 20:
        pairs = np.flatnonzero(data.mask[:-1] & data.mask[1:])
    d = data.force_n[pairs + 1] - data.force_n[pairs]
    return float(1.4826 * np.median(np.abs(d - np.median(d))) / np.sqrt(2.0))


@dc.dataclass(frozen=True)
class Staircase:
    """Step pulse widths (µs), early-plateau responses above baseline (N) and the fit."""

    pulse_width_us: np.ndarray
    response_n: np.ndarray
    baseline_n: float
    step_us: float
    u_thr_us: float
    u_sat_us: float
    f_sat_n: float
    notes: tuple[str, ...]


def staircase_thresholds(data: FitData, noise_n: float) -> Staircase:
    """u_thr and u_sat from the staircase: clipped linear recruitment fitted to the force
    between 25 % and 50 % of each step (activation has risen, little fatigue yet)."""
    t, f = data.time_s, data.force_n
    baseline = float(np.median(f[data.rest])) if data.rest.any() else float(np.nanmin(f))
    widths, responses, counts = [], [], []
    for p in data.segments.steps:
        d = p.t_stop - p.t_start
        window = (t >= p.t_start + 0.25 * d) & (t < p.t_start + 0.5 * d) & data.mask
        before = data.rest & (t < p.t_start) & (t >= p.t_start - 5.0)
        local = float(np.median(f[before])) if before.sum() >= 5 else baseline
        if window.any():
            widths.append(p.pulse_width_us)
            responses.append(float(np.mean(f[window])) - local)
            counts.append(int(window.sum()))
    u, r = np.array(widths), np.array(responses)
    levels = np.unique(u)
    step = float(np.median(np.diff(levels))) if len(levels) > 1 else float(levels[0])
    detectable = 5.0 * max(noise_n, 1e-9) / np.sqrt(min(counts))  # 5 σ of a window's mean
    if r.max() < detectable:
        raise RecordingError(
            data.file, "force", f"no staircase step raised the force above the noise (largest "
            f"step response {r.max():.3g} N, detectable {detectable:.3g} N): the muscle did not "
            "respond to the stimulation; check the electrodes and the force sensor")
    lo, hi = max(0.0, levels[0] - 2 * step), levels[-1] + 4 * step
    u_thr, u_sat, gain = _recruitment_grid(u, r, np.arange(lo, levels[-1], 5.0),
                                           np.arange(lo + 5.0, hi + 5.0, 5.0))
    u_thr, u_sat, gain = _recruitment_grid(u, r, np.arange(u_thr - 5.0, u_thr + 5.5, 1.0),
                                           np.arange(u_sat - 5.0, u_sat + 5.5, 1.0))
    notes = []
    if u_thr < levels[0]:
        notes.append(f"u_thr below the lowest step ({levels[0]:g} µs): extrapolated")
    if u_sat > levels[-1]:
        notes.append(f"the staircase did not saturate by {levels[-1]:g} µs: u_sat extrapolated")
    return Staircase(u, r, baseline, step, u_thr, u_sat, gain, tuple(notes))


def _recruitment_grid(u: np.ndarray, r: np.ndarray, thr: np.ndarray, sat: np.ndarray
                      ) -> tuple[float, float, float]:
    """Best (u_thr, u_sat, F) of r ≈ F·clip((u − u_thr)/(u_sat − u_thr), 0, 1) on a grid
    (F > 0 by linear least squares for each pair)."""
    T, S = np.meshgrid(thr, sat, indexing="ij")
    ok = (S > T + 0.5) & (T >= 0.0)
    T, S = T[ok], S[ok]
    e = np.clip((u[None, :] - T[:, None]) / (S - T)[:, None], 0.0, 1.0)
    ee = np.einsum("ij,ij->i", e, e)
    gain = np.where(ee > 0, (e @ r) / np.maximum(ee, 1e-12), 0.0)
    ssr = np.sum((r[None, :] - gain[:, None] * e) ** 2, axis=1)
    ssr[gain <= 0] = np.inf
    best = int(np.argmin(ssr))
    return float(T[best]), float(S[best]), float(gain[best])
