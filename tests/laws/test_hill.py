# ruff: noqa: N803, N806 - names follow the paper's notation (T, T_e, K, K_f, F_max, ...)
import numpy as np
import pytest

from hapc_drake.laws.hill import (
    active_force_length,
    fibre_state,
    force_velocity,
    pennation_cosine,
)

H = 1e-7


def slope(f, x, side):
    """One-sided finite-difference slope: side=-1 left, +1 right."""
    return side * (f(x + side * H) - f(x)) / H


def test_active_force_length_key_points():
    np.testing.assert_array_equal(active_force_length([0.0, 0.3, 0.4441, 1.8123, 2.5]), 0.0)
    assert active_force_length(1.0) == pytest.approx(1.0, abs=1e-15)
    y_t = 1.0 - 0.8616 * (0.95 - 0.73)
    assert active_force_length(0.73) == pytest.approx(y_t, abs=1e-14)


def test_active_force_length_c1_at_joins():
    for x in (0.4441, 0.73, 1.0, 1.8123):
        left = active_force_length(x - 1e-9)
        right = active_force_length(x + 1e-9)
        assert left == pytest.approx(right, abs=1e-8)
    assert slope(active_force_length, 0.73, -1) == pytest.approx(0.8616, abs=1e-5)
    assert slope(active_force_length, 0.73, +1) == pytest.approx(0.8616, abs=1e-5)
    for x in (0.4441, 1.0, 1.8123):
        assert slope(active_force_length, x, -1) == pytest.approx(0.0, abs=1e-5)
        assert slope(active_force_length, x, +1) == pytest.approx(0.0, abs=1e-5)


def test_active_force_length_shape():
    up = active_force_length(np.linspace(0.4441, 1.0, 2001))
    down = active_force_length(np.linspace(1.0, 1.8123, 2001))
    assert np.all(np.diff(up) >= 0) and np.all(np.diff(down) <= 0)
    x = np.linspace(0.0, 2.5, 5001)
    y = active_force_length(x)
    assert y.min() >= 0.0 and y.max() <= 1.0


def test_force_velocity():
    np.testing.assert_allclose(
        [force_velocity(v) for v in (-2.0, -1.0, 0.0, 1.0, 3.0)], [0, 0, 1, 1.4, 1.4], atol=1e-15
    )
    assert force_velocity(-0.5) == pytest.approx(0.5 / 3.0)  # (1 + v)/(1 - 4v)
    assert force_velocity(0.5) == pytest.approx(1.4 - 0.4 * 0.5 / 6.75)
    assert slope(force_velocity, 0.0, -1) == pytest.approx(5.0, rel=1e-5)
    assert slope(force_velocity, 0.0, +1) == pytest.approx(5.0, rel=1e-5)
    y = np.array([force_velocity(v) for v in np.linspace(-1.0, 1.0, 4001)])
    assert np.all(np.diff(y) > 0)


def test_fibre_state_no_pennation():
    l_norm, v_norm = fibre_state(0.35, -0.2, 0.25, 0.08, 0.0, 10.0)
    assert l_norm == pytest.approx(0.10 / 0.08)
    assert v_norm == pytest.approx(-0.2 / (10.0 * 0.08))


def test_fibre_state_pennated():
    l_opt, alpha0, l_ts, v_max = 0.1, np.deg2rad(20.0), 0.2, 10.0
    L = l_ts + l_opt * np.cos(alpha0)
    l_norm, _ = fibre_state(L, 0.0, l_ts, l_opt, alpha0, v_max)
    assert l_norm == pytest.approx(1.0, rel=1e-14)
    assert pennation_cosine(1.0, alpha0) == pytest.approx(np.cos(alpha0))
    # velocity is the time derivative of the length
    L, Ldot, dt = L + 0.01, 0.3, 1e-7
    l0, v = fibre_state(L, Ldot, l_ts, l_opt, alpha0, v_max)
    l1, _ = fibre_state(L + Ldot * dt, Ldot, l_ts, l_opt, alpha0, v_max)
    assert v == pytest.approx((l1 - l0) / dt / v_max, rel=1e-5)


def test_fibre_state_guard():
    l_norm, v_norm = fibre_state(np.array([0.1, 0.3]), 1.0, 0.2, 0.08, 0.0, 10.0)
    assert np.all(np.isfinite(l_norm)) and l_norm[0] > 0.0
    assert v_norm[0] == 0.0 and l_norm[1] == pytest.approx(1.25)
