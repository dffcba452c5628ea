"""The examples run as a user runs them, from a fresh folder, and write what they say."""

import csv
import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_phi_e_study_runs_and_writes_its_table_and_figure(tmp_path):
    done = subprocess.run([sys.executable, str(ROOT / "examples" / "phi_e_study.py")],
                          cwd=tmp_path, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    out = tmp_path / "results" / "phi_e_study"
    rows = list(csv.DictReader((out / "phi_e_study.csv").open()))
    assert [(r["phi_e"], r["behaviour"]) for r in rows] == [
        (v, b) for v in ("0.8", "0.9", "0.95") for b in ("high_error", "low_error")]
    # forgetting less (φ_e up) keeps more stiffness, so the robot assists more in each half
    for behaviour in ("high_error", "low_error"):
        exo = [float(r["exo_nm"]) for r in rows if r["behaviour"] == behaviour]
        assert exo == sorted(exo), (behaviour, exo)
    assert (out / "phi_e_study.png").stat().st_size > 10_000
    assert all((out / f"phi_e_{v}" / "summary.json").is_file() for v in ("0.80", "0.90", "0.95"))


def run_example(name: str, tmp_path: Path) -> tuple[Path, str]:
    """Run examples/<name>.py from `tmp_path` as a user would; its folder and its output."""
    done = subprocess.run([sys.executable, str(ROOT / "examples" / f"{name}.py")],
                          cwd=tmp_path, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    return tmp_path / "results" / name, done.stdout


def test_own_behaviour_builds_the_diagrams_and_its_patient_errs_more(tmp_path):
    out, said = run_example("own_behaviour", tmp_path)
    assert "station outputs: joint.position, joint.velocity" in said
    assert "controller inputs:  joint.position, joint.velocity" in said
    rows = list(csv.DictReader((out / "own_behaviour.csv").open()))
    assert [(r["patient"], r["behaviour"]) for r in rows] == [
        ("bundled", "high_error"), ("bundled", "low_error"),
        ("own", "stiff_knee_swing"), ("own", "low_error")]
    value = {(r["patient"], r["stretch"], m): float(r[m]) for r in rows
             for m in ("knee_error_deg", "knee_exo_nm")}
    # twice the knee deviation in swing: the knees err more and the exo works harder there
    assert value["own", "1", "knee_error_deg"] > 1.4 * value["bundled", "1", "knee_error_deg"]
    assert value["own", "1", "knee_exo_nm"] > 2 * value["bundled", "1", "knee_exo_nm"]
    # the same low-error behaviour after it: the knees' error as the bundled run's (±15 %)
    assert abs(value["own", "2", "knee_error_deg"] / value["bundled", "2", "knee_error_deg"]
               - 1) < 0.15
    scenario = (out / "own" / "scenario.yaml").read_text()
    assert "stiff_knee_swing" in scenario and "-24" in scenario
    assert "stiff_knee_swing" not in (out / "bundled" / "scenario.yaml").read_text()
    assert (out / "own_behaviour.png").stat().st_size > 10_000


def test_calibrate_and_simulate_recovers_the_synthetic_truth_and_uses_it(tmp_path):
    from hapc_drake.config.subject import load_subject

    out, said = run_example("calibrate_and_simulate", tmp_path)
    assert "fitted against true" in said
    params = list(csv.DictReader((out / "parameters.csv").open()))
    fits = {}
    for r in params:
        se = float(r["se"]) if r["se"] else None
        fits[r["muscle"], r["parameter"]] = (float(r["true"]), float(r["fitted"]), se,
                                              r["status"])
    assert {m for m, _ in fits} == {"quadriceps_r", "hamstrings_r"}
    pilot = load_subject(ROOT / "models" / "subjects" / "pilot.yaml")
    for muscle in ("quadriceps_r", "hamstrings_r"):
        def fit(name, muscle=muscle):
            return fits[muscle, name]
        for name in ("f_max_n", "t_rise_s", "t_fall_s", "t_fat_s", "t_rec_s"):
            true, fitted, _, _ = fit(name)
            assert abs(fitted / true - 1) < 0.03, (muscle, name, true, fitted)
        for name in ("u_thr_us", "u_sat_us"):
            assert abs(fit(name)[1] - fit(name)[0]) < 5.0, (muscle, name)
        assert abs(fit("mu_min")[1] / fit("mu_min")[0] - 1) < 0.1, muscle
        assert abs(fit("t_e_s")[1]) < 0.005 and abs(fit("offset_n")[1]) < 1.0, muscle
        for name, (true, fitted, se, status) in fits.items():
            if name[0] == muscle and status != "held":  # the uncertainty covers the error
                assert abs(fitted - true) <= 4 * se + 1e-9, (name, true, fitted, se)
        assert fit("beta")[1:] == (pilot.muscles[muscle].beta, None, "held")
    subject = load_subject(out / "subject.yaml")
    for muscle in ("quadriceps_r", "hamstrings_r"):  # the fits are what the file holds
        written = subject.muscles[muscle]
        for name in ("u_thr_us", "t_fat_s", "t_rec_s", "mu_min"):
            assert abs(getattr(written, name) / fits[muscle, name][1] - 1) < 1e-3, name
        assert written.model_muscle == pilot.muscles[muscle].model_muscle
    fitted = ("quadriceps_r", "hamstrings_r")  # every other muscle stays the pilot's
    assert ({m: p for m, p in subject.muscles.items() if m not in fitted}
            == {m: p for m, p in pilot.muscles.items() if m not in fitted})
    assert load_subject(out / "calibrated" / "subject.yaml") == subject
    runs = {r["model"]: r for r in csv.DictReader((out / "runs.csv").open())}
    assert set(runs) == {"calibrated", "pilot"}
    # the calibrated model tracks the true muscles' fatigue; the pilot's does not
    calibrated, uncalibrated = (float(runs[m]["fitness_error"]) for m in ("calibrated", "pilot"))
    assert calibrated < 1e-3 and calibrated < uncalibrated / 10, (calibrated, uncalibrated)
    assert all((out / f"{m}.fit.png").stat().st_size > 10_000
               for m in ("quadriceps_r", "hamstrings_r"))


def test_sweep_analysis_runs_its_cases_and_analyses_them(tmp_path):
    out, said = run_example("sweep_analysis", tmp_path)
    path = "human.behaviours[0].deviations[0].amplitude_deg"
    cases = list(csv.DictReader((out / "sweep" / "cases.csv").open()))
    assert [(r[path], r["variant"], r["status"]) for r in cases] == [
        (v, variant, "ok") for v in ("-16.0", "-8.0") for variant in ("HAPC", "HPC", "EPC", "FPC")]
    error = {(r[path], r["variant"]): float(r["rms_tracking_error_deg"]) for r in cases}
    assert error["-16.0", "HAPC"] > error["-8.0", "HAPC"]  # straying more, erring more
    exo = {(r[path], r["variant"]): float(r["rms_exo_torque_nm"]) for r in cases}
    assert all(exo[v, "FPC"] == 0 and exo[v, "EPC"] > 2 * exo[v, "HAPC"] for v in ("-16.0", "-8.0"))
    findings = json.loads((out / "sweep" / "findings.json").read_text())
    assert findings["patients"] == 2
    assert findings["share"]["epc_several_times_assistance"] == 1.0
    assert "the paper's findings over 2 patients" in said
    table = list(csv.DictReader((out / "normalised.csv").open()))
    assert [(r["knee_deviation_deg"], r["variant"]) for r in table] == [
        (v, variant) for v in ("-16.0", "-8.0") for variant in ("HAPC", "HPC", "EPC", "FPC")]
    for r in table:
        ratio = exo[r["knee_deviation_deg"], r["variant"]] / exo[r["knee_deviation_deg"], "HAPC"]
        assert abs(float(r["exo"]) - ratio) < 1e-4, r
        costs = {"HAPC": 4.0, "HPC": 4.0, "EPC": 2.0, "FPC": 3.0}[r["variant"]]
        assert float(r["hapc_same_costs"]) == costs
    assert all(float(r[c]) == 1.0 for r in table if r["variant"] == "HAPC"
               for c in ("error", "exo", "stim", "fatigue"))
    assert (out / "sweep_analysis.png").stat().st_size > 10_000
    assert (out / "knee_deviation.yaml").is_file()
    assert len(list((out / "sweep" / "cases").iterdir())) == 8
