"""A fitted parameter whose relative standard error is over RSE_LIMIT is flagged ("poorly
determined", or "near zero" within its absolute resolution) in its status, in the printed
table and in the JSON report; a well-determined fit flags nothing."""

import json

from hapc_drake.config.subject import MuscleParams
from hapc_drake.identification.fit import FLAGGED, RSE_LIMIT, fit_recording
from hapc_drake.identification.protocol import make_schedule
from hapc_drake.identification.report import table, write_summary
from hapc_drake.identification.synthetic import QUICK_SPEC, synthetic_recording

HAMSTRINGS_R = MuscleParams(u_thr_us=250, u_sat_us=600, t_fat_s=64.34, t_rec_s=65.27,
                            t_rise_s=0.2440, t_fall_s=0.0829, t_e_s=0.06, mu_min=0.13,
                            beta=0.1493)                                   # Table I
START = {"t_rise_s": 0.1976, "t_fall_s": 0.1632, "t_e_s": 0.0155, "t_fat_s": 50.5,
         "t_rec_s": 74.97, "mu_min": 0.1275, "beta": HAMSTRINGS_R.beta}


def fit(noise_n: float, offset_n: float):
    """One start on the short protocol: a few seconds."""
    rec = synthetic_recording(HAMSTRINGS_R, 400.0, noise_n, 0, make_schedule(QUICK_SPEC),
                              offset_n)
    return fit_recording(rec, START, "test", n_starts=1)


def check_flags(result) -> list[str]:
    """Flagged exactly where the relative SE is over the limit; the flagged names."""
    for e in result.estimates.values():
        over = e.se is not None and e.se > RSE_LIMIT * abs(e.value)
        assert e.flagged == over and (e.status in FLAGGED) == over, e
    return [e.name for e in result.estimates.values() if e.flagged]


def report(result, tmp_path) -> dict:
    return json.loads(write_summary(result, "hamstrings_r", tmp_path / "r.json").read_text())


def test_a_noisy_recording_flags_the_poorly_determined(tmp_path):
    result = fit(noise_n=80.0, offset_n=10.0)  # 20 % of F_max
    flagged = check_flags(result)
    mu_min = result.estimates["mu_min"]
    assert "mu_min" in flagged and mu_min.status == "poorly determined"
    assert mu_min.rse > RSE_LIMIT and "over the 30 % limit" in mu_min.note
    text = table(result)
    row = next(line for line in text.splitlines() if line.startswith("mu_min "))
    assert row.endswith(f"{100 * mu_min.rse:.1f}%  poorly determined")
    assert "flagged, relative SE over the 30 % limit: " in text
    assert f"mu_min {100 * mu_min.rse:.1f}% (poorly determined)" in text
    data = report(result, tmp_path)
    assert data["rse_limit"] == RSE_LIMIT and data["flagged"] == flagged
    assert data["parameters"]["mu_min"]["flagged"] is True


def test_a_value_near_zero_is_flagged_not_ok(tmp_path):
    """No sensor offset: the fitted offset is ~0 ± a fraction of a newton, a relative SE of
    about 100 %: flagged near zero (it was reported "ok")."""
    result = fit(noise_n=5.0, offset_n=0.0)
    assert check_flags(result) == ["offset_n"]
    offset = result.estimates["offset_n"]
    assert offset.status == "near zero" and offset.rse > 0.5
    assert "within the absolute resolution" in offset.note
    assert "flagged, relative SE over the 30 % limit: offset_n" in table(result)
    assert report(result, tmp_path)["parameters"]["offset_n"]["status"] == "near zero"


def test_a_well_determined_fit_flags_nothing(tmp_path):
    result = fit(noise_n=5.0, offset_n=10.0)
    assert check_flags(result) == []
    assert max(e.rse for e in result.estimates.values() if e.rse is not None) < RSE_LIMIT
    assert "flagged" not in table(result)
    data = report(result, tmp_path)
    assert data["flagged"] == [] and not any(p["flagged"] for p in data["parameters"].values())

