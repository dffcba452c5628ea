"""Controller variants and the comparison: variants disable what they should, the
normalisation and change arithmetic by hand, parallel = serial, and `hapc compare` end to end."""

import json

import numpy as np
import pytest

from hapc_drake.cli.main import main
from hapc_drake.comparison.runner import run_variants, variant_scenario
from hapc_drake.comparison.tables import hpc_to_hapc_changes, joint_muscles, normalised_table
from hapc_drake.config.scenario import load_scenario
from hapc_drake.ports import JOINT_NAMES
from hapc_drake.results.tables import align
from hapc_drake.sim.simulate import simulate
from tests.helpers import short_scenario


@pytest.fixture(scope="module")
def variant_ticks(tmp_path_factory):
    loaded = load_scenario(str(short_scenario(tmp_path_factory.mktemp("v"))))
    k = len(loaded.scenario.channels)
    return {v: align(simulate(variant_scenario(loaded, v)), k) for v in ("HAPC", "HPC", "EPC",
                                                                         "FPC")}


def test_variants_disable_what_they_should(variant_ticks):
    t = variant_ticks
    assert not t["FPC"].exo_torque.any()  # FES only: the exoskeleton never pushes
    assert t["FPC"].pulse_width.any()
    assert not t["EPC"].pulse_width.any()  # exoskeleton only: no stimulation ...
    assert np.all(t["EPC"].fitness == 1.0)  # ... so no fatigue
    assert t["EPC"].exo_torque.any()
    for name in ("HPC", "EPC", "FPC"):  # no adaptation: K = K⁰, γ = 1, r_fesb = r⁰
        assert np.all(t[name].stiffness == 340.0)
        assert np.all(t[name].gamma == 1.0)
    assert np.all(t["HPC"].r_fesb == np.deg2rad(6.0))
    hapc = t["HAPC"]
    assert hapc.stiffness[-1].max() < 340.0 and hapc.gamma[-1].min() < 1.0  # HAPC adapts
    assert hapc.r_fesb[-1] < np.deg2rad(6.0)  # the band follows the fitness


def summary(error, exo, stim, fatigue):
    """A hand-made whole-run summary: per-joint error/exo, per-muscle stim/fatigue."""
    muscles = ["quadriceps_r", "hamstrings_r", "quadriceps_l", "hamstrings_l"]
    run = {"rms_tracking_error_deg": dict(zip(JOINT_NAMES, error, strict=True)),
           "rms_exo_torque_nm": dict(zip(JOINT_NAMES, exo, strict=True)),
           "rms_stimulation_us": dict(zip(muscles, stim, strict=True)),
           "mean_fatigue": dict(zip(muscles, fatigue, strict=True))}
    run["overall"] = {
        "rms_tracking_error_deg": float(np.sqrt(np.mean(np.square(error)))),
        "rms_exo_torque_nm": float(np.sqrt(np.mean(np.square(exo)))),
        "rms_stimulation_us": float(np.sqrt(np.mean(np.square(stim)))),
        "mean_fatigue": float(np.mean(fatigue))}
    return {"whole_run": run}


@pytest.fixture
def pilot_muscles():
    loaded = load_scenario("pilot_experiment")
    return joint_muscles(loaded.scenario.channels, loaded.subject.muscles)


def test_normalisation_by_hand(pilot_muscles):
    summaries = {"HAPC": summary([2, 2, 2, 2], [4, 4, 4, 4], [100, 100, 100, 100],
                                 [0.01] * 4),
                 "EPC": summary([1, 1, 1, 1], [24, 24, 24, 24], [0, 0, 0, 0], [0] * 4)}
    hapc, epc = normalised_table(summaries, pilot_muscles)
    assert hapc["error_norm"] == hapc["exo_norm"] == hapc["stim_norm"] == 1.0
    assert hapc["sum_norm"] == pytest.approx(4.0)
    assert epc["error_norm"] == pytest.approx(0.5) and epc["exo_norm"] == pytest.approx(6.0)
    assert epc["stim_norm"] == 0.0 and epc["sum_norm"] == pytest.approx(6.5)
    # each sum is over the costs the variant has: EPC has no FES (no stimulation, no fatigue)
    assert hapc["sum_over"] == "error+exo+stim+fatigue" and epc["sum_over"] == "error+exo"
    assert epc["exo"] == pytest.approx(24.0)
    # per joint: the hips have no FES, so their sums hold error and assistance only
    assert hapc["sum_right_hip_norm"] == pytest.approx(2.0)
    assert hapc["sum_right_hip_over"] == "error+exo"
    assert hapc["sum_left_knee_norm"] == pytest.approx(4.0)
    assert epc["sum_left_knee_over"] == "error+exo"
    assert hapc["stim_right_hip_norm"] is None  # nothing to normalise by


def test_hpc_to_hapc_changes_by_hand(pilot_muscles):
    summaries = {"HAPC": summary([1.1, 2.0, 1.1, 2.2], [5, 4, 5, 4], [80, 60, 90, 60],
                                 [0.01, 0.02, 0.01, 0.02]),
                 "HPC": summary([1.0, 2.0, 1.0, 2.0], [10, 10, 10, 8], [100, 100, 100, 100],
                                [0.02, 0.02, 0.02, 0.02])}
    rows = {(r["joint"], r["quantity"]): r for r in
            hpc_to_hapc_changes(summaries, pilot_muscles, {"hip.exo": -49.0,
                                                           "knee.error.left": 8.0})}
    assert rows[("hip", "robotic assistance")]["right"] == pytest.approx(-50.0)
    assert rows[("hip", "robotic assistance")]["paper_mean"] == -49.0
    assert rows[("hip", "tracking error")]["mean"] == pytest.approx(10.0)
    assert rows[("knee", "robotic assistance")]["left"] == pytest.approx(-50.0)
    assert rows[("knee", "tracking error")]["left"] == pytest.approx(10.0)
    assert rows[("knee", "tracking error")]["paper_left"] == 8.0
    # knee FES right: RMS over quadriceps and hamstrings, sqrt((80² + 60²)/2) vs 100
    assert rows[("knee", "FES")]["right"] == pytest.approx(
        100 * (np.sqrt((80**2 + 60**2) / 2) - 100) / 100)
    assert rows[("knee", "muscle fatigue")]["right"] == pytest.approx(-25.0)
    assert ("hip", "FES") not in rows  # no FES at the hips in the pilot experiment


def test_parallel_runs_equal_serial_runs(tmp_path):
    scenario = str(short_scenario(tmp_path, cycles=2, variants="[HAPC, FPC]"))
    serial = run_variants(scenario, ["HAPC", "FPC"], tmp_path / "serial", jobs=1,
                          animation=False)
    parallel = run_variants(scenario, ["HAPC", "FPC"], tmp_path / "parallel", jobs=2)
    for variant in ("HAPC", "FPC"):
        a, b = dict(serial[variant]), dict(parallel[variant])
        a.pop("wall_time_s"), b.pop("wall_time_s")
        assert a == b
    assert (tmp_path / "serial" / "FPC" / "ticks.csv").read_text() == \
        (tmp_path / "parallel" / "FPC" / "ticks.csv").read_text()
    for variant in ("HAPC", "FPC"):  # the workers write animation.html unless told not to
        assert not (tmp_path / "serial" / variant / "animation.html").exists()
        assert (tmp_path / "parallel" / variant / "animation.html").stat().st_size > 1e4


def test_compare_end_to_end(tmp_path, capsys):
    scenario = short_scenario(tmp_path)
    out = tmp_path / "cmp"
    assert main(["compare", str(scenario), "--out", str(out), "--quiet"]) == 0
    printed = capsys.readouterr().out
    assert "| HAPC | 1 (" in printed and f"results: {out.resolve()}" in printed
    for variant in ("HAPC", "HPC", "EPC", "FPC"):
        assert (out / variant / "ticks.csv").is_file() and (out / variant / "summary.json")
        assert (out / variant / "animation.html").is_file()
    for name in ("comparison.csv", "comparison.json", "comparison.md", "comparison.png"):
        assert (out / name).stat().st_size > 0
    result = json.loads((out / "comparison.json").read_text())
    rows = {r["variant"]: r for r in result["variants"]}
    assert rows["HAPC"]["sum_norm"] == pytest.approx(4.0)
    assert rows["EPC"]["stim_norm"] == 0.0 and rows["FPC"]["exo_norm"] == 0.0
    assert result["hpc_to_hapc_percent"] is not None
    # a scenario without variants is refused before anything runs
    plain = tmp_path / "plain.yaml"
    plain.write_text(scenario.read_text().replace("variants: [HAPC, HPC, EPC, FPC]\n", ""))
    assert main(["compare", str(plain), "--out", str(tmp_path / "none")]) == 2
    assert "field 'variants'" in capsys.readouterr().err
    assert not (tmp_path / "none").exists()
