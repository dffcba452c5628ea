"""A short high/low-error scenario end to end: simulate, write the results folder, and check
the ILC laws hold cycle to cycle in cycles.csv and the behaviour switch shows in the metrics."""

import csv
import json

import numpy as np
import pytest

from hapc_drake.config.data_files import scenarios_dir
from hapc_drake.config.scenario import load_scenario
from hapc_drake.results.plots import write_figures
from hapc_drake.results.tables import align, write_results
from hapc_drake.sim.simulate import simulate
from tests.helpers import assert_ilc_laws_hold

PHI, K0 = 0.95, 340.0
CYCLES = 6  # per behaviour


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    folder = tmp_path_factory.mktemp("short")
    text = (scenarios_dir() / "high_low_error.yaml").read_text().replace(
        "cycles: 32", f"cycles: {CYCLES}")
    scenario_file = folder / "short.yaml"
    scenario_file.write_text(text.replace("subject: pilot", "subject: pilot"))
    loaded = load_scenario(str(scenario_file))
    log = simulate(loaded)
    out = folder / "results"
    out.mkdir()
    summary = write_results(out, loaded, log)
    figures = write_figures(out, align(log, len(loaded.scenario.channels)), loaded)
    return loaded, log, out, summary, figures


def read_csv(path):
    with path.open() as f:
        return list(csv.DictReader(f))


def test_files_and_tick_rate(run):
    loaded, log, out, summary, figures = run
    ticks = read_csv(out / "ticks.csv")
    duration = log.wall_s["simulated"]
    assert len(ticks) == pytest.approx(duration * 100, abs=2)  # one row per 100 Hz tick
    dt = np.diff([float(r["time"]) for r in ticks])
    np.testing.assert_allclose(dt, 0.01, atol=1e-9)
    row = ticks[-1]
    # ε = q_ref − q, in degrees
    assert float(row["err_left_knee"]) == pytest.approx(
        float(row["q_ref_left_knee"]) - float(row["q_left_knee"]), abs=1e-4)
    assert row["phase_right"] in ("stance", "swing")
    assert json.loads((out / "summary.json").read_text()) == summary
    for f in figures:
        assert f.stat().st_size > 10_000  # a real picture, not an empty canvas


def test_ilc_laws_hold_cycle_to_cycle(run):
    loaded, _, out, _, _ = run
    rows = read_csv(out / "cycles.csv")
    for leg in ("right", "left"):
        assert len([r for r in rows if r["leg"] == leg]) >= 2 * CYCLES - 2
    checked = assert_ilc_laws_hold(rows, loaded.scenario.channels, PHI, K0)
    assert checked >= 2 * (2 * CYCLES - 3)
    # the left leg starts half a cycle in (s = 0.5, inside stance): its first stance is
    # partial and teaches nothing, its first swing is whole; every later cycle is whole
    first_left = next(r for r in rows if r["leg"] == "left")
    assert (first_left["complete_stance"], first_left["complete_swing"]) == ("0", "1")
    assert all(r["complete_stance"] == r["complete_swing"] == "1" for r in rows
               if r is not first_left)


def test_behaviour_switch_shows_in_the_metrics(run):
    _, _, _, summary, _ = run
    high, low = summary["behaviours"]["high_error"], summary["behaviours"]["low_error"]
    error = {b: m["overall"]["rms_tracking_error_deg"] for b, m in (("high", high), ("low", low))}
    assert error["low"] < 0.7 * error["high"]
    assert low["overall"]["rms_exo_torque_nm"] < 0.5 * high["overall"]["rms_exo_torque_nm"]
    assert low["overall"]["rms_stimulation_us"] < high["overall"]["rms_stimulation_us"]
    assert summary["cycles_completed"]["right"] >= 2 * CYCLES - 1
