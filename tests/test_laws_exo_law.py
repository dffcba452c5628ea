# ruff: noqa: N803, N806 - names follow the paper's notation (T, T_e, K, K_f, F_max, ...)
import numpy as np
import pytest

from hapc_drake.laws.exo_law import critical_damping_coefficient, pd_torque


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
