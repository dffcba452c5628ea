"""The fit recovers known parameters from synthetic recordings, with honest uncertainties,
says that β cannot be identified at one frequency, and survives noise and trimming."""

import dataclasses as dc

import numpy as np
import pytest

from hapc_drake.config.subject import MuscleParams
from hapc_drake.identification.fit import fit_recording
from hapc_drake.identification.model import fatigue_equivalent
from hapc_drake.identification.protocol import make_schedule
from hapc_drake.identification.recording import RecordingError
from hapc_drake.identification.synthetic import QUICK_SPEC, synthetic_recording

QUADRICEPS_R = MuscleParams(u_thr_us=100, u_sat_us=700, t_fat_s=57.01, t_rec_s=59.87,
                            t_rise_s=0.2071, t_fall_s=0.1370, t_e_s=0.0, mu_min=0.07,
                            beta=0.0747)                                   # Table I
HAMSTRINGS_R = MuscleParams(u_thr_us=250, u_sat_us=600, t_fat_s=64.34, t_rec_s=65.27,
                            t_rise_s=0.2440, t_fall_s=0.0829, t_e_s=0.06, mu_min=0.13,
                            beta=0.1493)                                   # Table I
# Starting values: the mean of Table I (what a new hip muscle gets), not the truth.
START = {"t_rise_s": 0.1976, "t_fall_s": 0.1632, "t_e_s": 0.0155, "t_fat_s": 50.5,
         "t_rec_s": 74.97, "mu_min": 0.1275}
F_MAX, OFFSET = 400.0, 10.0
IDENTIFIABLE = ("t_rise_s", "t_fall_s", "t_rec_s", "t_fat_s")  # t_fat_s: given the true β
FREE = ("f_max_n", "offset_n", "u_thr_us", "u_sat_us", "t_rise_s", "t_fall_s", "t_e_s",
        "t_fat_s", "t_rec_s", "mu_min")


def truth(m: MuscleParams) -> dict[str, float]:
    return {"f_max_n": F_MAX, "offset_n": OFFSET, **dc.asdict(m)}


def fit(m: MuscleParams, noise_n=5.0, seed=0, quick=False, beta=None, starts=2, **trim):
    """Fit a synthetic recording of `m` (two starts: the landscape is benign, tests are
    short; the command's default is four)."""
    schedule = make_schedule(QUICK_SPEC) if quick else None
    rec = synthetic_recording(m, F_MAX, noise_n, seed, schedule, OFFSET).trimmed(**trim)
    return fit_recording(rec, {**START, "beta": m.beta if beta is None else beta}, "test",
                         n_starts=starts)


@pytest.fixture(scope="module")
def quadriceps():
    return fit(QUADRICEPS_R, starts=4)


@pytest.fixture(scope="module")
def hamstrings():
    return fit(HAMSTRINGS_R, seed=1)


def check_recovery(result, m: MuscleParams, rel: float, step_us: float) -> None:
    true = truth(m)
    for name in IDENTIFIABLE + ("f_max_n",):
        assert result.value(name) == pytest.approx(true[name], rel=rel), name
    for name in ("u_thr_us", "u_sat_us"):
        assert abs(result.value(name) - true[name]) < step_us, name
    assert abs(result.value("t_e_s") - m.t_e_s) < 0.005
    for name in FREE:  # the reported uncertainty covers the error
        e = result.estimates[name]
        assert abs(e.value - true[name]) <= 4.0 * e.se + 1e-9, (name, e)


@pytest.mark.parametrize("which", ["quadriceps", "hamstrings"])
def test_full_protocol_recovers_table_one(which, request):
    result = request.getfixturevalue(which)
    m = QUADRICEPS_R if which == "quadriceps" else HAMSTRINGS_R
    check_recovery(result, m, rel=0.02, step_us=5.0)      # far inside one 50 µs step
    assert result.value("mu_min") == pytest.approx(m.mu_min, rel=0.1)
    assert result.rms_n == pytest.approx(5.0, rel=0.03)   # residual = the sensor noise
    assert result.noise_n == pytest.approx(5.0, rel=0.05)
    assert result.r2 > 0.99 and result.warnings == ()
    for name in ("f_max_n", "u_thr_us", "u_sat_us", "t_rise_s", "t_fall_s", "t_rec_s"):
        assert result.estimates[name].status in ("ok", "correlated"), name


def test_beta_is_held_and_said_to_be_unidentifiable(quadriceps):
    r = quadriceps
    beta = r.estimates["beta"]
    assert beta.status == "held" and beta.se is None and beta.value == QUADRICEPS_R.beta
    assert "not identifiable at one stimulation frequency" in beta.note
    lo, hi = r.beta_family.beta_range
    assert lo == 0.0 and lo < QUADRICEPS_R.beta < hi < 0.3   # μ_min >= 0 bounds it above
    assert r.beta_family.jacobian_r2 > 0.9999               # J's β column is redundant
    for name in ("t_fat_s", "mu_min"):
        assert r.estimates[name].status == "conditional"
        assert "given beta only" in r.estimates[name].note
    # Each member of the family is an equally good explanation: same force, other numbers.
    i = len(r.beta_family.beta) // 2
    t_fat, mu_min = r.beta_family.t_fat_s[i], r.beta_family.mu_min[i]
    assert (t_fat, mu_min) == pytest.approx(fatigue_equivalent(
        r.value("t_fat_s"), r.value("t_rec_s"), r.value("mu_min"), r.value("beta"),
        r.beta_family.beta[i], 25.0))


def test_another_prior_beta_gives_the_equivalent_t_fat_and_mu_min():
    m = QUADRICEPS_R
    at_true, at_zero = fit(m, quick=True), fit(m, quick=True, beta=0.0)
    assert at_zero.value("beta") == 0.0
    assert at_zero.rms_n == pytest.approx(at_true.rms_n, rel=1e-5)   # equally good fit
    expected = fatigue_equivalent(at_true.value("t_fat_s"), at_true.value("t_rec_s"),
                                  at_true.value("mu_min"), m.beta, 0.0, 25.0)
    assert (at_zero.value("t_fat_s"), at_zero.value("mu_min")) == pytest.approx(expected,
                                                                                rel=0.02)
    incompatible = fit(m, quick=True, beta=0.9)               # would need μ_min < 0
    assert incompatible.value("beta") == pytest.approx(incompatible.beta_family.beta_range[1])
    assert incompatible.value("mu_min") == pytest.approx(0.0, abs=2e-3)
    assert any("does not fit this recording" in w for w in incompatible.warnings)


def test_noise_robustness_and_flags():
    m = HAMSTRINGS_R
    noisy = fit(m, noise_n=20.0, seed=2)                      # 5 % of F_max
    check_recovery(noisy, m, rel=0.05, step_us=10.0)
    very = fit(m, noise_n=80.0, quick=True)                   # 20 % of F_max, short protocol
    for name in FREE:
        e = very.estimates[name]
        assert abs(e.value - truth(m)[name]) <= 4.0 * e.se, name
    assert very.estimates["mu_min"].status == "poorly determined"
    assert abs(very.value("u_thr_us") - m.u_thr_us) < QUICK_SPEC.step_us


def test_trimmed_recording():
    """Start after the sub-threshold steps and stop halfway through the recovery test."""
    result = fit(QUADRICEPS_R, t_start=50.0, t_stop=629.0)
    check_recovery(result, QUADRICEPS_R, rel=0.03, step_us=50.0)
    assert len(result.data.segments.steps) == 14 and len(result.data.segments.probes) == 5
    assert any("u_thr below the lowest step (150 µs)" in w for w in result.warnings)


def test_a_muscle_that_does_not_respond():
    silent = dc.replace(QUADRICEPS_R, u_thr_us=900.0, u_sat_us=1000.0, pw_cap_us=1000.0)
    rec = synthetic_recording(silent, F_MAX, 5.0, 0, make_schedule(QUICK_SPEC))
    with pytest.raises(RecordingError, match="did not respond"):
        fit_recording(rec, {**START, "beta": 0.1})
    assert np.all(rec.force_n < 40.0)
