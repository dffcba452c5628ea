# ruff: noqa: N803, N806 - names follow the paper's notation (T, T_e, K, K_f, F_max, ...)
import numpy as np
import pytest

from hapc_drake.laws.ilc import phase_rms, update_gain, update_stiffness

R_DB = np.deg2rad(2.0)


def test_phase_rms():
    # samples 0.01, -0.02, 0.02 rad -> sum_sq 9e-4, mean 3e-4
    assert phase_rms(9e-4, 3, R_DB) == pytest.approx(np.sqrt(3e-4) / R_DB, rel=1e-14)
    np.testing.assert_allclose(phase_rms([4.0, 1.0], [0, 4], 0.5), [0.0, 1.0])
    assert phase_rms(0.0, 0, R_DB) == 0.0


def test_update_gain_by_hand_and_clipping():
    assert update_gain(1.0, 0.4, 0.95) == pytest.approx(0.95 + 0.05 * 0.4, rel=1e-14)
    assert update_gain(1.0, 5.0, 0.95) == 1.0
    assert update_gain(0.0, -1.0, 0.5) == 0.0
    np.testing.assert_allclose(update_gain([1.0, 0.5], [0.0, 0.5], 0.9), [0.9, 0.5])


def test_update_stiffness_by_hand():
    assert update_stiffness(340.0, 0.5, 0.95, 340.0) == pytest.approx(
        0.95 * 340.0 + 0.05 * 340.0 * 0.5, rel=1e-14
    )
    # not clipped above: a large error grows K beyond K0
    assert update_stiffness(340.0, 3.0, 0.95, 340.0) == pytest.approx(340.0 * 1.1)
    assert update_stiffness(1.0, -100.0, 0.5, 340.0) == 0.0


def test_convergence_to_fixed_points():
    gamma, k_exo = 1.0, 340.0
    rms = 0.3
    for _ in range(1000):
        gamma = update_gain(gamma, rms, 0.95)
        k_exo = update_stiffness(k_exo, rms, 0.95, 340.0)
    assert gamma == pytest.approx(rms, rel=1e-12)
    assert k_exo == pytest.approx(340.0 * rms, rel=1e-12)
    # geometric rate phi^n from the start
    g = 1.0
    for _ in range(10):
        g = update_gain(g, rms, 0.95)
    assert g == pytest.approx(rms + (1.0 - rms) * 0.95**10, rel=1e-12)
