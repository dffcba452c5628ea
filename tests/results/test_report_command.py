"""`hapc report DIR` says in words what it read, what it wrote and the session's headline
figures (no Python dict), with and without the session's own summary.json."""

import csv
import json
import shutil
from pathlib import Path

import pytest

from hapc_drake.cli.main import main
from hapc_drake.config.scenario import load_scenario
from hapc_drake.rig.recording import rig_columns


def as_session(run: Path, folder: Path, *, recorded: bool) -> Path:
    """A simulation's folder made a rig session's: ticks.csv with the columns a session adds
    (on time, no fault) and, when `recorded`, a summary.json with the session's `rig` block."""
    shutil.copytree(run, folder)
    ticks = folder / "ticks.csv"
    with ticks.open(newline="") as f:
        header, *rows = list(csv.reader(f))
    channels = load_scenario(str(folder / "scenario.yaml")).scenario.channels
    extra = [c for c in rig_columns(channels) if c not in header]
    values = [{"late_cause": "", "fault": "none", "fault_channel": ""}.get(c, "0") for c in extra]
    with ticks.open("w", newline="") as f:
        csv.writer(f).writerows([header + extra] + [row + values for row in rows])
    summary = folder / "summary.json"
    if recorded:
        data = json.loads(summary.read_text())
        data["rig"] = {"ended": "completed (duration reached)", "outcome": "completed",
                       "faults": [], "shutdown": []}
        summary.write_text(json.dumps(data))
    else:
        summary.unlink()
    return folder


@pytest.fixture(scope="module")
def run(tmp_path_factory) -> Path:
    """A 2 s `hapc simulate high_low_error` folder (no animation)."""
    out = tmp_path_factory.mktemp("report") / "run"
    assert main(["simulate", "high_low_error", "--duration", "2", "--no-animation", "--quiet",
                 "--out", str(out)]) == 0
    return out


@pytest.mark.parametrize("recorded", [True, False])
def test_report_prints_words(run, tmp_path, capsys, recorded):
    folder = as_session(run, tmp_path / "session", recorded=recorded)
    capsys.readouterr()
    assert main(["report", str(folder), "--no-animation"]) == 0
    out = capsys.readouterr().out
    assert "{" not in out and "':" not in out, out  # no dict, no repr
    lines = out.splitlines()
    record = "the session's own record in summary.json" if recorded else "no summary.json"
    assert lines[0] == (f"hapc report {folder}: read ticks.csv (2 s of ticks), scenario.yaml "
                        f"(scenario high_low_error, controller HAPC) and {record}")
    ended = "completed (duration reached)" if recorded else "unknown (no summary.json"
    assert lines[1].startswith(f"  session ended: {ended}")
    summary = json.loads((folder / "summary.json").read_text())
    cycles = summary["cycles_completed"]
    assert lines[1].endswith(f"gait cycles completed: right {cycles['right']}, left "
                             f"{cycles['left']}")
    o = summary["whole_run"]["overall"]
    assert lines[2] == (f"  whole session: RMS tracking error {o['rms_tracking_error_deg']:.2f} "
                        f"deg, RMS exo torque {o['rms_exo_torque_nm']:.2f} N·m, RMS stimulation "
                        f"{o['rms_stimulation_us']:.1f} µs, mean fatigue "
                        f"{o['mean_fatigue']:.4f} (controller estimate)")
    written = lines[3].split(": ", 1)[1].split(", ")
    assert lines[3].startswith(f"wrote {len(written)} files into {folder}: ")
    assert written[0] == "summary.json" and "rig_session.png" in written
    assert "animation.html" not in written and all((folder / name).is_file() for name in written)
