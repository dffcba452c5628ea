"""The forward model is the package's muscle step (not a copy of it), and β, T_fat, μ_min are
exactly interchangeable at one stimulation frequency — the reason β is held."""

import dataclasses as dc

import numpy as np
import pytest

from hapc_drake.config.muscle_bank import MuscleBank
from hapc_drake.config.subject import MuscleParams
from hapc_drake.identification.model import (
    NAMES,
    fatigue_equivalent,
    muscle_from,
    simulate,
    theta_from,
)
from hapc_drake.laws.muscle_states import MuscleStateModel, muscle_states_step

HAMSTRING = MuscleParams(joint="knee", direction="flexor", model_muscle="bifemsh",
                         u_thr_us=250, u_sat_us=600, t_fat_s=64.34, t_rec_s=65.27,
                         t_rise_s=0.244, t_fall_s=0.0829, t_e_s=0.06, mu_min=0.13, beta=0.1493)


def pulses(dt: float) -> np.ndarray:
    """Rest, a ramp through threshold and saturation, a long block, rest, a probe."""
    return np.concatenate([np.zeros(50), np.linspace(0, 800, 300), np.full(3000, 700.0),
                           np.zeros(500), np.full(100, 450.0), np.zeros(200)])


@pytest.mark.parametrize("muscle", [MuscleParams(), HAMSTRING])
def test_force_is_f_max_a_mu_of_the_muscle_bank_step(muscle):
    dt, f_max, offset = 0.01, 350.0, 7.5
    pw = pulses(dt)
    out = simulate(theta_from(muscle, f_max, offset), pw, dt, 25.0)
    model = MuscleStateModel(MuscleBank.from_params(["quadriceps_r"], [muscle]), dt, 25.0)
    b = model.bank
    a, adot, mu = np.zeros(1), np.zeros(1), np.ones(1)
    for k in range(len(pw)):
        assert out.activation[k] == a[0] and out.fitness[k] == mu[0]
        muscle_states_step(a, adot, mu, pw[k:k + 1], b.u_thr, b.u_sat, b.mu_min, b.t_fat,
                           b.t_rec, model.rho, model.dt, model.coef)
    assert np.allclose(out.force_n, offset + f_max * out.activation * out.fitness)
    assert out.force_n[:50].tolist() == [offset] * 50            # rested, unstimulated
    assert out.fitness.min() < 0.8 and out.activation.max() == pytest.approx(1.0, abs=1e-3)


def test_theta_round_trips_to_muscle_params():
    theta = theta_from(HAMSTRING, 300.0, 2.0)
    assert dict(zip(NAMES[:2], theta[:2], strict=True)) == {"f_max_n": 300.0, "offset_n": 2.0}
    assert muscle_from(theta, MuscleParams(joint="hip")) == dc.replace(HAMSTRING, joint="hip",
                                                                      direction="extensor",
                                                                      model_muscle="vasti",
                                                                      recruitment=0.2,
                                                                      pw_cap_us=800.0)


@pytest.mark.parametrize("beta_new", [0.0, 0.05, 0.2, 0.26])
def test_beta_t_fat_mu_min_are_interchangeable_at_one_frequency(beta_new):
    dt, m = 0.01, HAMSTRING
    pw = pulses(dt)
    t_fat, mu_min = fatigue_equivalent(m.t_fat_s, m.t_rec_s, m.mu_min, m.beta, beta_new, 25.0)
    other = dc.replace(m, beta=beta_new, t_fat_s=t_fat, mu_min=mu_min)
    a = simulate(theta_from(m, 400.0), pw, dt, 25.0).force_n
    b = simulate(theta_from(other, 400.0), pw, dt, 25.0).force_n
    assert np.max(np.abs(a - b)) < 1e-9                           # the same force, exactly
    # ... but not at another frequency: two frequencies would separate them.
    a40 = simulate(theta_from(m, 400.0), pw, dt, 40.0).force_n
    b40 = simulate(theta_from(other, 400.0), pw, dt, 40.0).force_n
    assert beta_new == m.beta or np.max(np.abs(a40 - b40)) > 0.05


def test_equivalent_of_itself_and_out_of_range():
    m = MuscleParams()
    assert fatigue_equivalent(m.t_fat_s, m.t_rec_s, m.mu_min, m.beta, m.beta, 25.0) == (
        pytest.approx(m.t_fat_s), pytest.approx(m.mu_min))
    _, mu_min = fatigue_equivalent(m.t_fat_s, m.t_rec_s, m.mu_min, m.beta, 0.9, 25.0)
    assert mu_min < 0  # the data of this muscle exclude β = 0.9
