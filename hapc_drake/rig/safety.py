"""The rig's limits as pure functions plus a latching watchdog: the last line of defence.

Everything here is plain Python + NumPy (no Drake), cheap enough to run every 100 Hz tick, and
fails safe: whatever a caller passes (NaN, ±inf, huge, negative, a NaN cap), the output never
exceeds the caps and never stimulates or pushes where it should not. Conventions follow the
station's port contract: joint order ``right_hip, right_knee, left_hip, left_knee``, flexion
positive, angles in rad, torques in N·m, pulse widths in µs, currents in mA, times in s.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from hapc_drake.body.exo_h3 import H3_JOINT_RANGES_RAD, H3_TORQUE_LIMIT_NM
from hapc_drake.ports import StationFault

# --- Device facts (protocols.md) --------------------------------------------------------------
# The H3's joint ranges and torque clamp are the exoskeleton's own facts (hapc_drake.body.exo_h3),
# imported above, so H3_JOINT_RANGES_RAD and H3_TORQUE_LIMIT_NM are still names of this module.

RM3_MAX_CURRENT_MA = 130.0
"""RehaMove3 current source limit, ±130 mA."""
RM3_MAX_PULSE_US = 16000.0
"""RehaMove3 pulse-width limit of the device as a whole (20–16000 µs)."""
RM3_LL_MAX_POINT_US = 4095.0
"""Longest single point of a low-level (``Ll_channel_config``) pulse: a 12-bit duration."""
H3_RANGE_MARGIN_RAD = math.radians(5.0)
"""Default band inside each range stop where only torque towards the inside passes: the rig's
choice of how far from the H3's stops to start refusing torque outwards, not an H3 fact."""
EXO_STALE_AFTER_S = 0.030
"""Exo reading age beyond which the data are stale (Technaid's driver: nothing for 30 ms)."""

# --- Fault codes (published on the station's ``station.fault`` port) --------------------------

FAULT_NONE = "none"
STALE_EXO = "stale_exo"
LATE_TICK = "late_tick"
TRANSPORT_ERROR = "transport_error"
NON_FINITE = "non_finite"
OPERATOR_STOP = "operator_stop"
ELECTRODE_ERROR = "electrode_error"
LIMIT_HIT = "limit_hit"
FAULT_CODES = (
    FAULT_NONE,
    STALE_EXO,
    LATE_TICK,
    TRANSPORT_ERROR,
    NON_FINITE,
    OPERATOR_STOP,
    ELECTRODE_ERROR,
    LIMIT_HIT,
)
"""Every code a ``StationFault`` may carry."""

_TIME_TOL_S = 1e-9
"""Float tolerance on time comparisons, so that 0.13 − 0.10 counts as exactly 30 ms."""


# --- Limits -----------------------------------------------------------------------------------


def _finite_nonneg(x: np.ndarray | float) -> np.ndarray:
    """`x` as floats with every non-finite or negative entry set to 0 (a broken cap means off)."""
    a = np.asarray(x, dtype=float)
    return np.where(np.isfinite(a) & (a > 0.0), a, 0.0)


def _unit_interval(x: float) -> float:
    """`x` clipped to [0, 1]; a non-finite factor counts as 0 (off)."""
    x = float(x)
    if not math.isfinite(x) or x <= 0.0:
        return 0.0
    return min(x, 1.0)


def safe_pulse_widths(
    command_us: np.ndarray,
    cap_us: np.ndarray | float,
    device_max_us: float,
    enabled: np.ndarray,
    ramp: float,
) -> np.ndarray:
    """Pulse width per channel (µs) that never exceeds min(cap, device max): what may go out.

    Non-finite or negative commands become 0, each channel is clamped to min(its cap, the
    device max), disabled channels (electrode error, stopped) are 0, and the result is scaled by
    the ramp factor (clipped to [0, 1]). The ramp scales the *width* because above threshold the
    muscle's recruitment, hence its force, grows monotonically with pulse width: a width scaled
    by r ≤ 1 recruits no more than the unscaled width, and starting from 0 the first part of the
    ramp stays below threshold (no response) before recruitment rises gradually. A non-finite or
    negative cap or device max is treated as 0 (that channel is off). The output has the
    shape of `enabled` (one entry per channel); a mismatched command shape raises ValueError.
    """
    cmd = np.asarray(command_us, dtype=float)
    on = np.asarray(enabled, dtype=bool)
    if cmd.shape != on.shape:
        raise ValueError(f"command_us has shape {cmd.shape}, enabled has shape {on.shape}")
    limit = np.minimum(_finite_nonneg(cap_us), _finite_nonneg(device_max_us))
    passes = on & np.isfinite(cmd) & (cmd > 0.0)
    return np.where(passes, np.minimum(cmd, limit), 0.0) * _unit_interval(ramp)


def safe_current_ma(
    requested: np.ndarray | float,
    cap_ma: np.ndarray | float,
    device_max_ma: float = RM3_MAX_CURRENT_MA,
) -> np.ndarray | float:
    """Pulse current amplitude (mA) clamped to [0, min(cap, device max)]; non-finite → 0.

    The amplitude is a magnitude (the codec builds the ±I phases of the biphasic pulse), so a
    negative request is a caller error and becomes 0 rather than its absolute value. Returns a
    float for a scalar request, else an array of the request's shape.
    """
    req = np.asarray(requested, dtype=float)
    limit = np.minimum(_finite_nonneg(cap_ma), _finite_nonneg(device_max_ma))
    out = np.where(np.isfinite(req) & (req > 0.0), np.minimum(req, limit), 0.0)
    return float(out) if out.ndim == 0 else out


def range_blocked(
    command_nm: np.ndarray,
    angles_rad: np.ndarray,
    ranges_rad: np.ndarray = H3_JOINT_RANGES_RAD,
    margin_rad: float = H3_RANGE_MARGIN_RAD,
) -> np.ndarray:
    """Which joints' torque the range rule blocks (bool per joint): for the ``limit_hit`` fault.

    Rule: within `margin_rad` of a stop, or beyond it, torque that pushes further towards that
    stop is blocked (positive = flexion towards the upper stop, negative towards the lower);
    torque towards the inside passes. A joint whose angle is not finite is blocked in both
    directions (we cannot tell which way is out). A negative or non-finite margin counts as 0.
    """
    cmd = np.asarray(command_nm, dtype=float)
    q = np.asarray(angles_rad, dtype=float)
    rng = np.asarray(ranges_rad, dtype=float)
    m = float(margin_rad)
    m = m if math.isfinite(m) and m > 0.0 else 0.0
    near_upper = q >= rng[:, 1] - m
    near_lower = q <= rng[:, 0] + m
    # NaN angle: both comparisons are False, so `~isfinite` blocks it explicitly.
    return ((cmd > 0.0) & near_upper) | ((cmd < 0.0) & near_lower) | ~np.isfinite(q)


def safe_torques(
    command_nm: np.ndarray,
    limit_nm: float = H3_TORQUE_LIMIT_NM,
    *,
    angles_rad: np.ndarray,
    ranges_rad: np.ndarray = H3_JOINT_RANGES_RAD,
    margin_rad: float = H3_RANGE_MARGIN_RAD,
    ramp: float = 1.0,
) -> np.ndarray:
    """Exo joint torques (N·m) that stay within ±limit and never push a joint out of its range.

    Non-finite commands become 0; the rest is clamped to ±`limit_nm` (a non-finite or negative
    limit counts as 0: no torque); torque blocked by `range_blocked` (near/beyond a stop and
    pushing outwards, or an unknown angle) becomes 0; finally everything is scaled by `ramp`
    (clipped to [0, 1]) so the exo too starts gently. The output never has a larger magnitude
    than the command, and never the opposite sign. `angles_rad` is required (keyword-only) so
    that a caller cannot forget the range protection.
    """
    cmd = np.asarray(command_nm, dtype=float)
    lim = float(_finite_nonneg(limit_nm))
    finite = np.isfinite(cmd)
    clamped = np.minimum(np.maximum(np.where(finite, cmd, 0.0), -lim), lim)  # np.clip is slower
    blocked = range_blocked(clamped, angles_rad, ranges_rad, margin_rad)
    return np.where(blocked, 0.0, clamped) * _unit_interval(ramp)


def ramp_factor(t_s: float, ramp_s: float) -> float:
    """Start-up scale factor: 0 before start, linear 0 → 1 over `ramp_s`, then 1.

    Linear (not smooth) on purpose: it is monotone, its slope is bounded by 1/ramp_s, and with
    width scaling (see `safe_pulse_widths`) the first part of the ramp lies below the muscle's
    threshold, which already softens the onset. A non-finite time gives 0; `ramp_s` ≤ 0 (or
    non-finite) means no ramp: 1 from t = 0.
    """
    t = float(t_s)
    if not math.isfinite(t) or t < 0.0:
        return 0.0
    r = float(ramp_s)
    if not math.isfinite(r) or r <= 0.0 or t >= r:
        return 1.0
    return t / r


# --- Watchdog ---------------------------------------------------------------------------------


NO_FAULT = StationFault(FAULT_NONE, "", math.nan)
"""The value the station publishes while nothing is wrong."""


def first_non_finite(signals: Mapping[str, np.ndarray]) -> tuple[str, int] | None:
    """(name, flat index) of the first NaN/inf in `signals` (in dict order), or None if clean."""
    for name, value in signals.items():
        ok = np.isfinite(value)
        if not ok.all():
            return name, int(np.flatnonzero(~np.ravel(ok))[0])
    return None


class Watchdog:
    """Latching per-tick check of staleness, transport, NaNs and the operator stop.

    `check` is fed once per tick and returns the latched fault (the first one, with its time)
    or None while healthy; once tripped it keeps returning that fault until `reset`. When several
    faults appear in the same tick the most root-cause one is kept, in this order: operator stop,
    transport error, electrode error, stale exo, non-finite; the others are named in the
    message. A tick too late for the devices' budgets is the lateness policy's to judge
    (hapc_drake.rig.lateness); it trips `late_tick` through `trip`.
    """

    def __init__(
        self,
        stale_after_s: float = EXO_STALE_AFTER_S,
    ) -> None:
        """`stale_after_s`: max exo reading age (age > it trips; exactly it does not)."""
        if not (math.isfinite(stale_after_s) and stale_after_s > 0.0):
            raise ValueError(f"stale_after_s must be a positive duration (s), got {stale_after_s}")
        self.stale_after_s = float(stale_after_s)
        self._fault: StationFault | None = None
        self._first_check_s: float | None = None
        self._stop_request: tuple[str, float | None] | None = None

    @property
    def tripped(self) -> bool:
        """Whether a fault is latched."""
        return self._fault is not None

    @property
    def fault(self) -> StationFault:
        """The latched fault, or ``NO_FAULT``."""
        return self._fault if self._fault is not None else NO_FAULT

    def request_stop(self, reason: str = "operator stop", time_s: float | None = None) -> None:
        """Ask for an operator stop; it trips at the next `check` (or now, if `time_s` given)."""
        if time_s is not None:
            self.trip(OPERATOR_STOP, reason, time_s)
        else:
            self._stop_request = (reason, None)

    def trip(self, code: str, message: str, time_s: float,
             channel: int | None = None) -> StationFault:
        """Latch a fault detected elsewhere (e.g. an electrode error answer); first one wins."""
        if code not in FAULT_CODES or code == FAULT_NONE:
            raise ValueError(f"unknown fault code {code!r}; expected one of {FAULT_CODES[1:]}")
        if self._fault is None:
            self._fault = StationFault(code, message, float(time_s), channel)
        return self._fault

    def reset(self) -> None:
        """Clear the latch (operator acknowledged); staleness counts afresh from the next check."""
        self._fault = None
        self._first_check_s = None
        self._stop_request = None

    def check(
        self,
        now_s: float,
        last_exo_reading_time_s: float | None,
        transport_error: str | None,
        signals: Mapping[str, np.ndarray],
        *,
        electrode_error_channel: int | None = None,
    ) -> StationFault | None:
        """One tick's check: the latched fault (new or earlier), or None if all is healthy.

        `last_exo_reading_time_s` is on the same clock as `now_s`; None means no complete
        reading yet, and its age is counted from the first check since construction/reset.
        A reading time in the future by more than the stale limit (clock mismatch) also trips
        ``stale_exo``. `signals` holds everything the loop read or computed this tick.
        """
        if self._first_check_s is None:
            self._first_check_s = now_s
        if self._fault is not None:
            return self._fault
        found = self._detect(
            now_s, last_exo_reading_time_s, transport_error, signals, electrode_error_channel
        )
        if not found:
            return None
        code, message, channel = found[0]
        if len(found) > 1:
            message += " (also: " + ", ".join(f[0] for f in found[1:]) + ")"
        self._fault = StationFault(code, message, float(now_s), channel)
        return self._fault

    def _detect(
        self,
        now_s: float,
        last_exo_s: float | None,
        transport_error: str | None,
        signals: Mapping[str, np.ndarray],
        electrode_channel: int | None,
    ) -> list[tuple[str, str, int | None]]:
        """Every fault present this tick as (code, message, channel), most root-cause first."""
        found: list[tuple[str, str, int | None]] = []
        if self._stop_request is not None:
            found.append((OPERATOR_STOP, self._stop_request[0], None))
        if transport_error is not None:
            found.append((TRANSPORT_ERROR, f"transport error: {transport_error}", None))
        if electrode_channel is not None:
            found.append((ELECTRODE_ERROR, f"electrode error on channel {electrode_channel}",
                          int(electrode_channel)))
        stale = self._stale_message(now_s, last_exo_s)
        if stale is not None:
            found.append((STALE_EXO, stale, None))
        bad = first_non_finite(signals)
        if bad is not None:
            found.append((NON_FINITE, f"non-finite value in signal {bad[0]!r} at index {bad[1]}",
                          bad[1]))
        return found

    def _stale_message(self, now_s: float, last_exo_s: float | None) -> str | None:
        """Why the exo data are stale, or None if the last reading is recent enough."""
        if last_exo_s is None:
            reference, what = self._first_check_s, "no exo reading since the watchdog started"
        else:
            reference, what = last_exo_s, "last complete exo reading"
        age = now_s - reference  # type: ignore[operator]
        if not math.isfinite(age):
            return f"exo reading time not finite ({last_exo_s})"
        limit = self.stale_after_s + _TIME_TOL_S
        if age > limit:
            return f"{what} {age * 1e3:.1f} ms ago (limit {self.stale_after_s * 1e3:.1f} ms)"
        if age < -limit:
            return f"exo reading time {-age * 1e3:.1f} ms in the future (clock mismatch)"
        return None
