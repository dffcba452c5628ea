"""Model mismatch and the calibration that closes it, as a user runs them (README, issue 10):
record the mismatched subject's true muscles through the isometric protocol, identify them,
rerun `model_mismatch` with the identified subject."""

import json

import pytest

from hapc_drake.cli.main import main
from hapc_drake.config.scenario import load_scenario


@pytest.fixture(scope="module")
def calibrated(tmp_path_factory):
    """The README's sequence: per channel a synthetic recording from the true muscle and its
    identification into one subject file; then both runs of model_mismatch."""
    tmp = tmp_path_factory.mktemp("calibration")
    subject = tmp / "calibrated.yaml"
    for m in load_scenario("model_mismatch").scenario.channels:
        recording = tmp / "recordings" / f"{m}.csv"
        assert main(["identify", "--synthetic", "--truth", "model_mismatch", "--muscle", m,
                     str(recording)]) == 0
        assert main(["identify", "--muscle", m, str(recording), "--subject", str(subject)]) == 0
    assert main(["simulate", "model_mismatch", "--quiet", "--out", str(tmp / "before")]) == 0
    assert main(["simulate", "model_mismatch", "--subject", str(subject), "--quiet", "--out",
                 str(tmp / "after")]) == 0
    return tuple(json.loads((tmp / f / "summary.json").read_text())["whole_run"]
                 for f in ("before", "after")) + (tmp,)


def test_the_uncalibrated_estimate_parts_from_the_truth(calibrated):
    before, _, tmp = calibrated
    assert (tmp / "before" / "fitness.png").is_file()
    o = before["overall"]
    assert o["rms_fitness_error"] > 0.002
    # the true thresholds are 50 µs higher: the muscles work, and tire, less than the model says
    assert o["mean_true_fatigue"] < 0.8 * o["mean_fatigue"]


def test_calibration_makes_the_estimate_track_the_truth(calibrated):
    before, after, _ = calibrated
    assert after["overall"]["rms_fitness_error"] < 0.2 * before["overall"]["rms_fitness_error"]
    for m, miss in after["rms_fitness_error"].items():
        assert miss <= max(0.25 * before["rms_fitness_error"][m], 2e-4), m
    true, est = after["mean_true_fatigue"], after["mean_fatigue"]
    for m in true:
        assert est[m] == pytest.approx(true[m], rel=0.15, abs=2e-4), m
