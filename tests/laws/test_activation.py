# ruff: noqa: N803, N806 - names follow the paper's notation (T, T_e, K, K_f, F_max, ...)
import numpy as np
import pytest

from hapc_drake.laws.activation import ActivationModel, excitation, step_matrices

# Table I: right quad, right ham, left quad, left ham
T_RISE = np.array([0.2071, 0.2440, 0.1428, 0.1963])
T_FALL = np.array([0.1370, 0.0829, 0.2533, 0.1797])
T_E = np.array([0.0, 0.06, 0.0, 0.002])
DT = 0.01


def two_pole_step(t, T, Te):
    return 1.0 - (T * np.exp(-t / T) - Te * np.exp(-t / Te)) / (T - Te)


def test_excitation():
    np.testing.assert_allclose(
        [excitation(pw, 100.0, 700.0) for pw in (0.0, 100.0, 250.0, 400.0, 700.0, 900.0)],
        [0.0, 0.0, 0.25, 0.5, 1.0, 1.0],
    )
    assert excitation(0.0, 0.0, 500.0) == 0.0  # off channel even with a 0 threshold
    assert excitation(1e-9, 0.0, 500.0) > 0.0


def test_first_order_step_is_exact():
    T = 0.2071
    ad, bd = step_matrices(T, 0.0, DT)
    x = ad @ np.zeros(2) + bd * 1.0
    assert x[0] == pytest.approx(1.0 - np.exp(-DT / T), rel=1e-14)
    assert x[1] == pytest.approx((1.0 - x[0]) / T, rel=1e-14)
    x = np.zeros(2)
    for _ in range(50):
        x = ad @ x + bd
    assert x[0] == pytest.approx(1.0 - np.exp(-50 * DT / T), rel=1e-13)


def test_rise_and_fall_selection():
    model = ActivationModel(T_RISE[[0, 2]], T_FALL[[0, 2]], [0.0, 0.0], DT)
    a, _ = model.step(np.zeros(2), np.zeros(2), np.ones(2))
    np.testing.assert_allclose(a, 1.0 - np.exp(-DT / T_RISE[[0, 2]]), rtol=1e-14)
    a, _ = model.step(np.ones(2), np.zeros(2), np.zeros(2))
    np.testing.assert_allclose(a, np.exp(-DT / T_FALL[[0, 2]]), rtol=1e-14)
    # mixed: muscle 0 rises, muscle 1 falls in the same call
    a, _ = model.step(np.array([0.0, 1.0]), np.zeros(2), np.array([1.0, 0.0]))
    np.testing.assert_allclose(
        a, [1.0 - np.exp(-DT / T_RISE[0]), np.exp(-DT / T_FALL[2])], rtol=1e-14
    )


@pytest.mark.parametrize("T,Te", [(0.2440, 0.06), (0.1963, 0.002), (0.06, 0.2440)])
def test_second_order_step_matches_two_pole_solution(T, Te):
    ad, bd = step_matrices(T, Te, DT)
    x = np.zeros(2)
    for k in range(1, 151):
        x = ad @ x + bd
        assert x[0] == pytest.approx(two_pole_step(k * DT, T, Te), abs=1e-12)


def test_repeated_and_nearly_repeated_pole():
    tau = 0.1
    t = 0.5
    expected = 1.0 - np.exp(-t / tau) * (1.0 + t / tau)
    for Te in (tau, tau * (1 + 1e-9), tau * (1 + 1e-5)):
        ad, bd = step_matrices(tau, Te, DT)
        assert np.all(np.isfinite(ad)) and np.all(np.isfinite(bd))
        x = np.zeros(2)
        for _ in range(50):
            x = ad @ x + bd
        assert x[0] == pytest.approx(expected, abs=1e-6 if Te != tau else 1e-13)
    # derivative of the repeated-pole response: t/tau^2 · e^{-t/tau}
    ad, bd = step_matrices(tau, tau, DT)
    x = ad @ np.zeros(2) + bd
    assert x[1] == pytest.approx(DT / tau**2 * np.exp(-DT / tau), rel=1e-12)


def test_zoh_semigroup_and_shapes():
    ad1, bd1 = step_matrices(T_FALL, T_E, DT)
    ad2, bd2 = step_matrices(T_FALL, T_E, 2 * DT)
    assert ad1.shape == (4, 2, 2) and bd1.shape == (4, 2)
    np.testing.assert_allclose(np.einsum("kij,kjl->kil", ad1, ad1), ad2, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(np.einsum("kij,kj->ki", ad1, bd1) + bd1, bd2, rtol=1e-12)


def test_model_vectorised_table_i():
    model = ActivationModel(T_RISE, T_FALL, T_E, DT)
    assert model.Ad_rise.shape == (4, 2, 2) and model.Bd_fall.shape == (4, 2)
    a, adot = np.zeros(4), np.zeros(4)
    for _ in range(300):
        a, adot = model.step(a, adot, np.ones(4))
        assert np.all((a >= 0.0) & (a <= 1.0))
    t = 300 * DT
    expected = [
        1 - np.exp(-t / T_RISE[0]),
        two_pole_step(t, T_RISE[1], T_E[1]),
        1 - np.exp(-t / T_RISE[2]),
        two_pole_step(t, T_RISE[3], T_E[3]),
    ]
    np.testing.assert_allclose(a, expected, atol=1e-12)


def test_bad_time_constants():
    with pytest.raises(ValueError):
        step_matrices(0.0, 0.0, DT)
    with pytest.raises(ValueError):
        step_matrices(0.1, -0.01, DT)
