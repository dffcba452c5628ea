"""The benchmark runner works (its figures are measured by `hapc bench`, not asserted here)."""

import argparse
import sys
from pathlib import Path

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


def fake_bench(monkeypatch) -> list:
    """Replace the minutes of cases by a record of the model `hapc bench` would give them."""
    from hapc_drake.bench import suite

    calls = []

    def run_bench(quick: bool, osim: Path) -> dict:
        calls.append(osim)
        return {}

    monkeypatch.setattr(suite, "run_bench", run_bench)
    monkeypatch.setattr(suite, "table", lambda result: "the table")
    return calls


def installed_elsewhere(monkeypatch, tmp_path) -> Path:
    """`hapc` installed into a virtual environment (not run from the checkout), run from a
    checkout at tmp_path/checkout; HAPC_REFERENCE_DIR unset."""
    from hapc_drake.config import data_files

    site = tmp_path / "venv" / "lib" / "python3" / "site-packages"
    site.mkdir(parents=True)
    monkeypatch.setattr(data_files, "SOURCE_ROOT", site)
    monkeypatch.delenv("HAPC_REFERENCE_DIR", raising=False)
    checkout = tmp_path / "checkout"
    checkout.mkdir()
    monkeypatch.chdir(checkout)
    return tmp_path / "shared" / "reference"


def bench(osim: Path | None = None) -> None:
    from hapc_drake.bench.command import cmd_bench

    assert cmd_bench(argparse.Namespace(out=None, quick=True, osim=osim)) == 0


def test_bench_finds_the_model_beside_the_checkout_not_in_the_package(monkeypatch, tmp_path,
                                                                      capsys):
    calls = fake_bench(monkeypatch)
    reference = installed_elsewhere(monkeypatch, tmp_path)
    reference.mkdir(parents=True)
    (reference / "gait10dof18musc.osim").write_text("<OpenSimDocument/>")
    bench()
    assert calls == [reference / "gait10dof18musc.osim"]
    assert capsys.readouterr().out == "the table\n"
    monkeypatch.setenv("HAPC_REFERENCE_DIR", str(tmp_path / "mine"))
    bench()
    assert calls[-1] == tmp_path / "mine" / "gait10dof18musc.osim"


def test_bench_without_the_model_says_where_to_put_it_and_runs(monkeypatch, tmp_path, capsys):
    calls = fake_bench(monkeypatch)
    reference = installed_elsewhere(monkeypatch, tmp_path)
    bench()
    assert calls == [reference / "gait10dof18musc.osim"]  # the Drake cases still run
    said, table = capsys.readouterr().out.splitlines()
    assert said == (f"hapc bench: no OpenSim model at {reference / 'gait10dof18musc.osim'}: "
                    f"put gait10dof18musc.osim and subject01_walk_IK.mot in {reference} "
                    "(../shared/reference from the checkout, as the README says), set "
                    "HAPC_REFERENCE_DIR to their folder, or pass --osim; the Drake cases run, "
                    "the OpenSim peer is skipped")
    assert table == "the table"
    bench(tmp_path / "absent.osim")
    assert f"--osim {tmp_path / 'absent.osim'}: no such file" in capsys.readouterr().out
