# ruff: noqa: N803, N806 - names follow the paper's notation (T, T_e, K, K_f, F_max, ...)
import numpy as np
import pytest

from hapc_drake.laws.fatigue import (
    fitness_rate,
    fitness_step,
    frequency_factor,
    steady_state_fitness,
)

# Table I rows: (T_fat, T_rec, mu_min, beta)
TABLE_I = [
    (57.01, 59.87, 0.07, 0.0747),
    (64.34, 65.27, 0.13, 0.1493),
    (36.05, 69.56, 0.17, 0.2453),
    (44.58, 105.19, 0.14, 0.2347),
]


def test_frequency_factor():
    assert frequency_factor(25.0, 0.0747) == pytest.approx(1.0 - 0.0747 + 0.0747 * 0.0625)
    assert frequency_factor(25.0, 0.0747) == pytest.approx(0.92996875, rel=1e-14)
    assert frequency_factor(0.0, 0.3) == pytest.approx(0.7)
    np.testing.assert_allclose(frequency_factor([50.0, 25.0], 0.2), [0.85, 0.8125])
    with pytest.raises(ValueError):
        frequency_factor(100.0, 0.1)
    with pytest.raises(ValueError):
        frequency_factor([25.0, 120.0], 0.1)


def test_fitness_rate_by_hand():
    # (0.1 - 0.5)*0.9*0.4/50 + (1 - 0.5)*(1 - 0.36)/100
    assert fitness_rate(0.5, 0.4, 0.1, 50.0, 100.0, 0.9) == pytest.approx(0.00032, rel=1e-12)
    assert fitness_rate(1.0, 0.0, 0.1, 50.0, 100.0, 0.9) == 0.0


def test_recovery_closed_form():
    T_rec, mu0, dt = 59.87, 0.3, 0.01
    mu = mu0
    for _ in range(3000):
        mu = fitness_step(mu, 0.0, 0.07, 57.01, T_rec, 0.93, dt)
    assert mu == pytest.approx(1.0 - (1.0 - mu0) * np.exp(-30.0 / T_rec), rel=1e-12)


def test_step_agrees_with_rate_for_small_dt():
    mu, a, args = 0.8, 0.6, (0.07, 57.01, 59.87, 0.93)
    dt = 1e-4
    new = fitness_step(mu, a, *args, dt)
    assert (new - mu) / dt == pytest.approx(fitness_rate(mu, a * mu, *args), rel=1e-3)


def test_fatigue_is_bounded_and_monotone_under_full_stimulation():
    mu, prev = 1.0, 1.0
    for _ in range(20000):
        mu = fitness_step(mu, 1.0, 0.07, 57.01, 59.87, 0.93, 0.01)
        assert 0.07 <= mu <= prev
        prev = mu


@pytest.mark.parametrize("T_fat,T_rec,mu_min,beta", TABLE_I)
def test_steady_state_is_a_root_in_range(T_fat, T_rec, mu_min, beta):
    rho = frequency_factor(25.0, beta)
    a = np.linspace(0.0, 1.0, 11)
    mu = steady_state_fitness(a, mu_min, T_fat, T_rec, rho)
    assert mu[0] == pytest.approx(1.0)
    assert np.all((mu >= mu_min) & (mu <= 1.0))
    np.testing.assert_allclose(fitness_rate(mu, a * mu, mu_min, T_fat, T_rec, rho), 0.0, atol=1e-15)
    assert np.all(np.diff(mu) < 0)  # more activation, lower fitness


def test_steady_state_linear_case_and_convergence():
    # T_fat == T_rec removes the quadratic term: mu* = 1/(1 + rho*a*(1 - mu_min))
    mu = steady_state_fitness(1.0, 0.1, 50.0, 50.0, 1.0)
    assert mu == pytest.approx(1.0 / (1.0 + 0.9), rel=1e-12)
    # long stimulation with fitness_step settles on the steady state
    mu_t = 1.0
    for _ in range(5000):
        mu_t = fitness_step(mu_t, 0.7, 0.07, 57.01, 59.87, 0.93, 0.2)
    assert mu_t == pytest.approx(steady_state_fitness(0.7, 0.07, 57.01, 59.87, 0.93), rel=1e-9)
