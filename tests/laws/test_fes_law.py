# ruff: noqa: N803, N806 - names follow the paper's notation (T, T_e, K, K_f, F_max, ...)
import numpy as np
import pytest

from hapc_drake.laws.fes_law import fes_band_radius, fes_gain, pulse_width, stimulate

R0 = np.deg2rad(6.0)


def test_fes_gain_right_quadriceps():
    K_f = fes_gain(100.0, 700.0, R0)
    assert K_f == pytest.approx(600.0 / (2 * 0.10471975511965977), rel=1e-14)
    assert K_f == pytest.approx(2864.788975654116, rel=1e-12)


def test_pulse_width_by_hand():
    K_f = fes_gain(100.0, 700.0, R0)
    # error of r0 (6 deg) beyond the band, fresh muscle, full gain -> half range
    assert pulse_width(R0, 1.0, 1.0, K_f, 100.0, 700.0, 1000.0) == pytest.approx(400.0)
    # mu = 0.8, gamma = 0.5, 0.05 rad -> 100 + 0.4*K_f*0.05
    expected = 100.0 + 0.8 * 0.5 * K_f * 0.05
    assert pulse_width(0.05, 0.8, 0.5, K_f, 100.0, 700.0, 1000.0) == pytest.approx(expected)


def test_only_one_muscle_of_pair_is_active():
    dq = 0.05  # more flexion wanted
    flexor, extensor = +1.0 * dq, -1.0 * dq  # Δq̄_f = direction·Δq_f
    assert pulse_width(flexor, 1.0, 1.0, 3000.0, 250.0, 600.0, 1000.0) > 250.0
    assert pulse_width(extensor, 1.0, 1.0, 3000.0, 100.0, 700.0, 1000.0) == 0.0
    # the whole bank: joint error −0.05 (more extension wanted) on a flexor/extensor pair
    out = np.zeros(2)
    stimulate(np.array([-0.05]), np.array([0, 0]), np.array([1.0, -1.0]), np.ones(2),
              np.ones(2), np.array([0, 1]), np.full(2, 3000.0), np.full(2, 100.0),
              np.full(2, 700.0), np.full(2, 1000.0), out)
    assert out[0] == 0.0 and out[1] == pytest.approx(100.0 + 3000.0 * 0.05)


def test_zero_cases_and_caps():
    K_f = 3000.0
    for dq, mu, gamma in [(0.0, 1.0, 1.0), (-0.1, 1.0, 1.0), (0.1, 0.0, 1.0), (0.1, 1.0, 0.0)]:
        assert pulse_width(dq, mu, gamma, K_f, 100.0, 700.0, 1000.0) == 0.0
    # large error saturates at u_sat; a lower safety cap wins
    assert pulse_width(1.0, 1.0, 1.0, K_f, 100.0, 700.0, 1000.0) == 700.0
    assert pulse_width(1.0, 1.0, 1.0, K_f, 100.0, 700.0, 450.0) == 450.0
    assert pulse_width(1.0, 1.0, 1.0, K_f, 100.0, 700.0, 300.0) == 300.0


def test_band_radius_follows_mean_fitness_down_to_the_dead_band():
    r0, r_db = np.deg2rad(6.0), np.deg2rad(2.0)
    assert fes_band_radius(r0, np.array([1.0, 0.5]), r_db) == pytest.approx(0.75 * r0)
    # mean μ = 1/3 puts r⁰·mean μ exactly on r_db; below it the band is held there
    assert fes_band_radius(r0, np.array([1 / 3, 1 / 3]), r_db) == pytest.approx(r_db)
    assert fes_band_radius(r0, np.array([0.1, 0.2]), r_db) == r_db
    assert fes_band_radius(r0, np.array([]), r_db) == r0  # no channel: the fixed band
