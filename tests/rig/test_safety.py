"""Rig safety limits and watchdog: property tests over random and adversarial inputs."""

import math
import time

import hypothesis.extra.numpy as hnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hapc_drake.rig import safety as S

ADVERSARIAL = [math.nan, math.inf, -math.inf, 1e308, -1e308, -1.0, -0.0, 0.0, 5e-324, 2.2e-308,
               -5e-324, 1e-300, 4095.0, 16000.0, 130.0, 50.0, -50.0]
any_float = st.one_of(st.sampled_from(ADVERSARIAL),
                      st.floats(allow_nan=True, allow_infinity=True, allow_subnormal=True))
four = hnp.arrays(np.float64, 4, elements=any_float)
bools4 = hnp.arrays(np.bool_, 4)
unit = st.floats(0.0, 1.0)
ramp_any = st.one_of(unit, any_float)
LO, HI = S.H3_JOINT_RANGES_RAD[:, 0], S.H3_JOINT_RANGES_RAD[:, 1]
angles4 = hnp.arrays(np.float64, 4, elements=st.one_of(
    st.floats(-1.0, 2.5), st.sampled_from([math.nan, math.inf, -math.inf, *LO, *HI])))
M = S.H3_RANGE_MARGIN_RAD


def _limit(cap, dev):
    """Reference limit: min(cap, device max), a non-finite or negative one meaning 0."""
    cap = np.where(np.isfinite(cap) & (cap > 0), cap, 0.0)
    dev = dev if math.isfinite(dev) and dev > 0 else 0.0
    return np.minimum(cap, dev)


# --- pulse widths and current -------------------------------------------------------------------


@given(cmd=four, cap=four, dev=any_float, on=bools4, ramp=ramp_any)
def test_pulse_widths_never_exceed_caps(cmd, cap, dev, on, ramp):
    out = S.safe_pulse_widths(cmd, cap, dev, on, ramp)
    assert out.shape == (4,) and np.all(np.isfinite(out))
    assert np.all(out >= 0.0)
    assert np.all(out <= _limit(cap, dev))
    assert np.all(out[~on] == 0.0)
    bad = ~np.isfinite(cmd) | (cmd <= 0)
    assert np.all(out[bad] == 0.0)
    assert np.all(out[~bad] <= cmd[~bad])  # never amplifies


@given(cmd=four, cap=four, on=bools4, r1=unit, r2=unit)
def test_pulse_width_ramp_is_monotone(cmd, cap, on, r1, r2):
    lo, hi = sorted((r1, r2))
    a = S.safe_pulse_widths(cmd, cap, S.RM3_LL_MAX_POINT_US, on, lo)
    b = S.safe_pulse_widths(cmd, cap, S.RM3_LL_MAX_POINT_US, on, hi)
    assert np.all(a <= b)


def test_pulse_widths_by_hand():
    cmd = np.array([300.0, 5000.0, math.nan, -20.0])
    cap = np.array([250.0, 600.0, 600.0, 600.0])
    out = S.safe_pulse_widths(cmd, cap, 500.0, np.array([True, True, True, True]), 1.0)
    np.testing.assert_array_equal(out, [250.0, 500.0, 0.0, 0.0])
    out = S.safe_pulse_widths(cmd, cap, 500.0, np.array([True, False, True, True]), 0.5)
    np.testing.assert_array_equal(out, [125.0, 0.0, 0.0, 0.0])
    assert np.all(S.safe_pulse_widths(cmd, math.nan, 500.0, np.ones(4, bool), 1.0) == 0.0)
    assert np.all(S.safe_pulse_widths(cmd, cap, 500.0, np.ones(4, bool), math.nan) == 0.0)
    with pytest.raises(ValueError, match="shape"):
        S.safe_pulse_widths(np.zeros(3), cap, 500.0, np.ones(4, bool), 1.0)


@given(req=any_float, cap=any_float)
def test_current_never_exceeds_caps(req, cap):
    out = S.safe_current_ma(req, cap)
    assert isinstance(out, float) and math.isfinite(out)
    assert 0.0 <= out <= float(_limit(np.array(cap), S.RM3_MAX_CURRENT_MA))


def test_current_by_hand():
    assert S.safe_current_ma(25.0, 40.0) == 25.0
    assert S.safe_current_ma(200.0, 500.0) == 130.0
    assert S.safe_current_ma(-25.0, 40.0) == 0.0
    np.testing.assert_array_equal(S.safe_current_ma(np.array([10.0, 60.0]), 50.0), [10.0, 50.0])


# --- torques ------------------------------------------------------------------------------------


@given(cmd=four, q=angles4, limit=st.one_of(st.floats(0.0, 100.0), any_float), ramp=ramp_any)
def test_torques_limited_and_never_push_out_of_range(cmd, q, limit, ramp):
    out = S.safe_torques(cmd, limit, angles_rad=q, ramp=ramp)
    lim = limit if math.isfinite(limit) and limit > 0 else 0.0
    assert out.shape == (4,) and np.all(np.isfinite(out))
    assert np.all(np.abs(out) <= lim)
    assert np.all(out[~np.isfinite(cmd)] == 0.0)
    assert np.all(out[~np.isfinite(q)] == 0.0)
    assert np.all(out[q >= HI - M] <= 0.0)  # near/beyond the flexion stop: no more flexion
    assert np.all(out[q <= LO + M] >= 0.0)  # near/beyond the extension stop: no more extension
    fin = np.isfinite(cmd)
    assert np.all(np.sign(out[fin]) * np.sign(cmd[fin]) >= 0.0)  # never reverses
    assert np.all(np.abs(out[fin]) <= np.abs(cmd[fin]))


@given(cmd=hnp.arrays(np.float64, 4, elements=st.floats(-200.0, 200.0)),
       q=hnp.arrays(np.float64, 4, elements=st.floats(0.2, 1.0)))
def test_torques_pass_clamped_inside_the_range(cmd, q):
    # 0.2 … 1 rad (11° … 57°) is well inside every joint's range, away from the 5° margins.
    np.testing.assert_array_equal(S.safe_torques(cmd, angles_rad=q), np.clip(cmd, -50.0, 50.0))


def test_torques_by_hand_at_the_stops():
    q = np.deg2rad([102.0, 102.0, -28.0, -3.0])  # within 5° of: hip/knee max, hip/knee min
    out = S.safe_torques(np.array([10.0, -10.0, -10.0, 10.0]), angles_rad=q)
    np.testing.assert_array_equal(out, [0.0, -10.0, 0.0, 10.0])
    assert S.range_blocked(np.array([10.0, -10.0, -10.0, 10.0]), q).tolist() == [
        True, False, True, False]
    q_out = np.deg2rad([110.0, -8.0, 20.0, 20.0])  # beyond the stops: only the way back passes
    out = S.safe_torques(np.array([60.0, -5.0, math.inf, 20.0]), angles_rad=q_out)
    np.testing.assert_array_equal(out, [0.0, 0.0, 0.0, 20.0])
    np.testing.assert_array_equal(
        S.safe_torques(np.array([-60.0, 5.0, 0.0, 0.0]), angles_rad=q_out), [-50.0, 5.0, 0, 0])
    np.testing.assert_array_equal(
        S.safe_torques(np.array([20.0] * 4), angles_rad=np.full(4, 0.5), ramp=0.25), [5.0] * 4)


# --- ramp factor --------------------------------------------------------------------------------


@given(t1=any_float, t2=any_float, ramp_s=st.one_of(st.floats(0.0, 10.0), any_float))
def test_ramp_factor_in_unit_interval_and_monotone(t1, t2, ramp_s):
    a, b = S.ramp_factor(t1, ramp_s), S.ramp_factor(t2, ramp_s)
    assert 0.0 <= a <= 1.0 and 0.0 <= b <= 1.0
    if math.isfinite(t1) and math.isfinite(t2) and t1 <= t2:
        assert a <= b


def test_ramp_factor_by_hand():
    assert S.ramp_factor(-0.01, 2.0) == 0.0
    assert S.ramp_factor(0.0, 2.0) == 0.0
    assert S.ramp_factor(0.5, 2.0) == 0.25
    assert S.ramp_factor(2.0, 2.0) == 1.0 and S.ramp_factor(100.0, 2.0) == 1.0
    assert S.ramp_factor(0.0, 0.0) == 1.0 and S.ramp_factor(math.nan, 2.0) == 0.0


# --- watchdog -----------------------------------------------------------------------------------

PERIOD = 0.01


def healthy_signals(n: int) -> dict[str, np.ndarray]:
    """Finite signals of one tick."""
    return {"joint.position": np.full(4, 0.1 * (n % 7)), "exo.torque": np.full(4, 3.0),
            "fes.pulse_width": np.array([300.0, 0.0, 0.0, 250.0])}


def run_ticks(wd, n_ticks, fault_at=None, inject=None):
    """Tick the watchdog at 100 Hz with a fresh exo reading every tick; `inject(kwargs)` at
    tick `fault_at`. Returns the result per tick."""
    out = []
    for n in range(n_ticks):
        now = 1.0 + n * PERIOD
        kw = dict(now_s=now, last_exo_reading_time_s=now - 0.004, transport_error=None,
                  signals=healthy_signals(n))
        if n == fault_at:
            inject(kw)
        out.append(wd.check(**kw))
    return out


INJECTIONS = {
    S.TRANSPORT_ERROR: lambda kw: kw.update(transport_error="CAN bus off"),
    S.NON_FINITE: lambda kw: kw["signals"].update({"exo.torque": np.array([0, 0, np.nan, 0])}),
    S.STALE_EXO: lambda kw: kw.update(last_exo_reading_time_s=kw["now_s"] - 0.031),
    S.ELECTRODE_ERROR: lambda kw: kw.update(electrode_error_channel=2),
}


@pytest.mark.parametrize("code", sorted(INJECTIONS))
def test_watchdog_trips_at_the_right_tick_and_latches(code):
    wd = S.Watchdog()
    results = run_ticks(wd, 40, fault_at=17, inject=INJECTIONS[code])
    assert all(r is None for r in results[:17])
    fault = results[17]
    assert fault is not None and fault.code == code
    assert fault.time_s == pytest.approx(1.0 + 17 * PERIOD)
    assert all(r is fault for r in results[17:])  # latched, healthy input afterwards
    assert wd.tripped and wd.fault is fault
    if code == S.NON_FINITE:
        assert "'exo.torque'" in fault.message and fault.channel == 2
    if code == S.ELECTRODE_ERROR:
        assert fault.channel == 2
    wd.reset()
    assert not wd.tripped and wd.fault is S.NO_FAULT
    assert all(r is None for r in run_ticks(wd, 10))


def test_watchdog_keeps_the_first_fault():
    wd = S.Watchdog()
    f1 = wd.check(1.0, 0.9, None, {})
    f2 = wd.check(1.01, 1.009, "serial gone", {"x": np.array([np.inf])})
    assert f1.code == S.STALE_EXO and f2 is f1 and f1.time_s == 1.0
    assert wd.trip(S.ELECTRODE_ERROR, "ch 1", 1.02, channel=1) is f1


def test_watchdog_same_tick_priority_names_the_others():
    wd = S.Watchdog()
    f = wd.check(1.0, 0.9, "timeout", {"q": np.array([np.nan])})
    assert f.code == S.TRANSPORT_ERROR
    assert "stale_exo" in f.message and "non_finite" in f.message


def test_watchdog_stale_at_exactly_30_ms_does_not_trip():
    """Age > 30 ms trips, age == 30 ms (to 1 ns of float rounding) does not. At 100 Hz with a
    last reading at 1.10 s: checks at 1.11, 1.12, 1.13 (age 30 ms) pass, 1.14 (40 ms) trips."""
    wd = S.Watchdog()
    last = 1.10
    assert [wd.check(t, last, None, {}) for t in (1.11, 1.12, 1.13)] == [None] * 3
    f = wd.check(1.14, last, None, {})
    assert f.code == S.STALE_EXO and f.time_s == 1.14 and "40.0 ms" in f.message
    wd2 = S.Watchdog()
    assert wd2.check(0.130, 0.100, None, {}) is None  # 0.13 − 0.10 = 0.0300000000000000027
    assert wd2.check(0.130001, 0.100, None, {}).code == S.STALE_EXO
    wd3 = S.Watchdog(stale_after_s=0.05)
    assert wd3.check(1.05, 1.0, None, {}) is None
    assert wd3.check(1.0501, 1.0, None, {}).code == S.STALE_EXO


def test_watchdog_stale_without_any_reading_and_clock_mismatch():
    wd = S.Watchdog()
    assert wd.check(5.00, None, None, {}) is None  # counted from the first check
    assert wd.check(5.03, None, None, {}) is None
    assert wd.check(5.04, None, None, {}).code == S.STALE_EXO
    assert S.Watchdog().check(5.0, 5.1, None, {}).code == S.STALE_EXO  # reading in future
    assert S.Watchdog().check(5.0, math.nan, None, {}).code == S.STALE_EXO


def test_watchdog_operator_stop_and_fault_codes():
    wd = S.Watchdog()
    assert wd.check(1.0, 1.0, None, {}) is None
    wd.request_stop("operator pressed stop")
    f = wd.check(1.01, 1.01, None, {})
    assert f.code == S.OPERATOR_STOP and f.message == "operator pressed stop"
    wd = S.Watchdog()
    assert wd.trip(S.LATE_TICK, "tick 35 ms after the one before", 2.0).code == S.LATE_TICK
    with pytest.raises(ValueError, match="unknown fault code"):
        wd.trip("oops", "", 0.0)
    assert set(S.FAULT_CODES) >= {"none", "stale_exo", "late_tick", "transport_error",
                                  "non_finite", "operator_stop", "electrode_error", "limit_hit"}


finite = st.floats(-1e6, 1e6)


@settings(max_examples=50)
@given(ages=st.lists(st.floats(0.0, 0.030), min_size=1, max_size=60),
       sigs=st.lists(hnp.arrays(np.float64, st.integers(0, 8), elements=finite), max_size=5))
def test_watchdog_does_not_trip_on_healthy_input(ages, sigs):
    wd = S.Watchdog()
    signals = {f"s{i}": a for i, a in enumerate(sigs)}
    for n, age in enumerate(ages):
        now = 100.0 + n * PERIOD
        assert wd.check(now, now - age, None, signals) is None


def test_per_tick_cost_of_the_safety_layer():
    """Watchdog.check (10 signals) + safe_pulse_widths + safe_torques for 4 joints/4 channels:
    ≈ 25 µs on the development machine; assert a loose bound (a busy CI box is slower)."""
    wd = S.Watchdog()
    sig = {f"s{i}": np.zeros(4) for i in range(10)}
    cmd, cap, on = np.array([300.0, 0, 250, 500]), np.full(4, 400.0), np.ones(4, bool)
    tq, q = np.array([10.0, -60, 5, 20]), np.deg2rad([10.0, 100, -28, 3])
    n = 2000
    t = time.perf_counter()
    for i in range(n):
        now = i * PERIOD
        wd.check(now, now - 0.005, None, sig)
        S.safe_pulse_widths(cmd, cap, S.RM3_LL_MAX_POINT_US, on, 0.5)
        S.safe_torques(tq, angles_rad=q)
    per_tick = (time.perf_counter() - t) / n
    assert not wd.tripped
    assert per_tick < 2e-3, f"{per_tick * 1e6:.0f} µs per tick"
