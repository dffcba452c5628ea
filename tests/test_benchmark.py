"""The benchmark runner works (its figures are measured by `hapc bench`, not asserted here)."""

import sys

import pytest

from hapc_drake.bench import opensim_peer
from hapc_drake.bench.suite import case_controller_tick, case_scenario, table
from hapc_drake.config.scenario import load_scenario


def test_scenario_and_tick_cases_run_and_report():
    loaded = load_scenario("high_low_error")
    case = case_scenario("hapc_high_low_error", loaded, 1, duration_s=2.0)
    assert case["simulated_s"] == 2.0 and case["realtime_factor"] > 0
    # the run's cost in floors measured beside it, and what that is at the nominal 25 µs floor
    assert len(case["floor_us_runs"]) == 1 and case["per_tick_floors"] > 0
    assert case["realtime_factor_at_nominal_floor"] == pytest.approx(
        1e6 / (case["per_tick_floors"] * 25.0 * 100.0))
    accuracy = case["accuracy_vs_reference"]
    assert accuracy["reference_plant"]["integrator"] == "runge_kutta3"
    # the whole run and the one behaviour a 2 s run reaches, 4 headline metrics each
    assert accuracy["metrics"] == len(accuracy["deviations"]) == 8
    for d in accuracy["deviations"].values():
        assert d["relative"] == pytest.approx((d["value"] - d["reference"]) / d["reference"])
    tick = case_controller_tick(loaded, 3.0)
    assert tick["per_tick_us"] > 0 and tick["ticks"] >= 200
    text = table({"machine": {"cpu": "x", "cores": 2, "python": "3"},
                  "cases": [case, tick, {"name": "opensim_peer", "skipped": "no opensim"}]})
    assert "hapc_high_low_error" in text and "skipped" in text and "vs reference" in text


def test_peer_is_skipped_cleanly_without_opensim(monkeypatch, tmp_path, capsys):
    monkeypatch.setitem(sys.modules, "opensim", None)  # `import opensim` now fails
    with pytest.raises(opensim_peer.PeerUnavailable, match=r"pip install \.\[peer\]"):
        opensim_peer.run_opensim_peer(tmp_path / "model.osim", duration_s=0.1)
    assert opensim_peer.main(["--osim", str(tmp_path / "model.osim")]) == 0
    assert "skipping the peer case" in capsys.readouterr().err
