# ruff: noqa: N803, N806 - names follow the paper's notation (T, T_e, K, K_f, F_max, ...)
import numpy as np
import pytest

from hapc_drake.laws.dead_zone import dead_zone_rate
from hapc_drake.laws.exo_law import (
    critical_damping_coefficient,
    exo_torques,
    measured_error_rates,
    pd_torque,
    sampled_error_rates,
)

DT, ALPHA = 0.01, 0.5
BAND = np.full(4, 0.02)
OUTSIDE = np.full(4, 0.1)  # every joint's error beyond the band


def test_critical_damping_discriminant_zero():
    for inertia, K in [(1.0, 340.0), (0.35, 100.0), (2.5, 17.0)]:
        c_cr = critical_damping_coefficient(inertia)
        B = c_cr * np.sqrt(K)
        assert B**2 - 4 * inertia * K == pytest.approx(0.0, abs=1e-9 * B**2)
    assert critical_damping_coefficient(4.0) == pytest.approx(4.0)


def test_unit_mass_spring_damper_no_overshoot():
    inertia, K, q_ref = 1.0, 340.0, 0.3
    c_cr = critical_damping_coefficient(inertia)
    q, qd, dt = 0.0, 0.0, 1e-4
    for _ in range(20000):
        tau = pd_torque(K, c_cr, q_ref - q, -qd, 1e6)
        qd += tau / inertia * dt  # semi-implicit Euler
        q += qd * dt
        assert q <= q_ref + 1e-9
    assert q == pytest.approx(q_ref, abs=1e-6)
    # analytic critical response at t = 0.1 s: q_ref·(1 - (1 + w t) e^{-w t})
    w, t = np.sqrt(K / inertia), 0.1
    q, qd = 0.0, 0.0
    for _ in range(1000):
        qd += pd_torque(K, c_cr, q_ref - q, -qd, 1e6) / inertia * dt
        q += qd * dt
    assert q == pytest.approx(q_ref * (1 - (1 + w * t) * np.exp(-w * t)), rel=5e-3)


def test_pd_torque_by_hand_and_clip():
    assert pd_torque(100.0, 2.0, 0.1, 0.5, 50.0) == pytest.approx(100 * 0.1 + 2 * 10 * 0.5)
    assert pd_torque(340.0, 2.0, 1.0, 0.0, 50.0) == 50.0
    assert pd_torque(340.0, 2.0, -1.0, 0.0, 50.0) == -50.0
    assert pd_torque(400.0, 1.0, 0.1, 1.0, 10.0) == 10.0


def test_dead_zone_rate_is_the_rate_outside_the_band_only():
    assert dead_zone_rate(0.1, 0.05, -2.0) == -2.0
    assert dead_zone_rate(-0.1, 0.05, 3.0) == 3.0
    assert dead_zone_rate(0.03, 0.05, 3.0) == 0.0
    assert dead_zone_rate(0.05, 0.05, 3.0) == 0.0  # on the edge the dead zone is still flat


def measured(err, tangent, velocity):
    rate = np.full(4, np.nan)
    measured_error_rates(np.asarray(err, float), BAND, np.asarray(tangent, float),
                         np.asarray(velocity, float), rate)
    return rate


def test_measured_rate_is_minus_the_velocity_normal_to_the_path():
    """ε̇ = t̂(t̂ᵀq̇) − q̇ per leg: 0 along the tangent, −q̇ normal to it, 0 inside the band."""
    t = np.array([0.6, 0.8, 1.0, 0.0])  # right leg (0.6, 0.8); left leg along the hip axis
    np.testing.assert_allclose(measured(OUTSIDE, t, [0.3, 0.4, 2.0, 0.0]), 0.0, atol=1e-15)
    np.testing.assert_allclose(measured(OUTSIDE, t, [-0.8, 0.6, 0.0, -1.5]),
                               [0.8, -0.6, 0.0, 1.5], atol=1e-15)
    # q̇ = (1, 0) on the right leg: t̂ᵀq̇ = 0.6, t̂·0.6 − q̇ = (0.36 − 1, 0.48)
    np.testing.assert_allclose(measured(OUTSIDE, t, [1.0, 0.0, 0.0, 0.0]),
                               [-0.64, 0.48, 0.0, 0.0], atol=1e-15)
    inside = [0.1, 0.01, -0.01, 0.1]  # right knee and left hip within the band
    np.testing.assert_allclose(measured(inside, t, [1.0, 0.0, 0.0, -1.5]),
                               [-0.64, 0.0, 0.0, 1.5], atol=1e-15)


def test_sampled_rate_is_the_filtered_backward_difference():
    dq_prev, rate = np.zeros(4), np.zeros(4)
    err = np.array([0.05, -0.05, 0.01, 0.0])  # Δq_e = 0.03, −0.03, 0, 0
    sampled_error_rates(err, BAND, DT, ALPHA, dq_prev, rate)
    np.testing.assert_allclose(dq_prev, [0.03, -0.03, 0.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(rate, [1.5, -1.5, 0.0, 0.0], atol=1e-12)  # α·0.03/0.01
    sampled_error_rates(err, BAND, DT, ALPHA, dq_prev, rate)  # no change: the rate decays
    np.testing.assert_allclose(rate, [0.75, -0.75, 0.0, 0.0], atol=1e-12)


def test_exo_torques_pd_on_the_dead_zone_with_the_given_rate():
    K, K_index = np.array([100.0, 400.0]), np.array([0, 1, 1, 0])
    c_cr, rate = np.full(4, 2.0), np.array([0.5, 0.0, -1.0, 0.0])
    dq, tau = np.empty(4), np.empty(4)
    exo_torques(np.array([0.05, 0.01, 0.12, -0.03]), rate, BAND, K, K_index, c_cr, 50.0, dq, tau)
    np.testing.assert_allclose(dq, [0.03, 0.0, 0.1, -0.01], atol=1e-15)
    np.testing.assert_allclose(tau, [100 * 0.03 + 2 * 10 * 0.5, 0.0, 400 * 0.1 - 2 * 20 * 1.0,
                                     -100 * 0.01], atol=1e-12)


def test_a_jump_of_the_reference_injects_no_rate_when_measured():
    """The closest point changes branch between two ticks (ε jumps from −0.1 to +0.08 rad)
    while the joints move steadily at 0.5 rad/s normal to both branches: the measured rate
    stays −0.5 rad/s; the sampled difference jumps to −0.5 + α·(0.14/dt + 0.5) = 6.75 rad/s."""
    t = np.array([1.0, 0.0, 1.0, 0.0])  # both branches along the hip axis
    v = np.array([0.0, 0.5, 0.0, 0.0])
    before, after = np.array([0.0, -0.1, 0.0, 0.0]), np.array([0.0, 0.08, 0.0, 0.0])
    assert measured(before, t, v)[1] == measured(after, t, v)[1] == -0.5
    dq_prev, rate = np.zeros(4), np.zeros(4)
    dq_prev[1], rate[1] = -0.08, -0.5  # steady before the jump (Δq_e = ε + band)
    sampled_error_rates(after, BAND, DT, ALPHA, dq_prev, rate)
    assert rate[1] == pytest.approx(-0.5 + ALPHA * ((0.06 + 0.08) / DT + 0.5))
    assert rate[1] > 6.0
