"""`hapc rig` as a user runs it, in a subprocess: Ctrl-C and SIGTERM end cleanly with Ll_stop
first and within 100 ms, SIGKILL loses at most the last second and `hapc report` remakes the
summary and figures from what is left; bad input is refused before anything opens."""

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from hapc_drake.cli.main import main
from tests.helpers import tolerant_rig_scenario

HAPC = [sys.executable, "-m", "hapc_drake.cli"]


def rows_in(path: Path) -> int:
    if not path.is_file():
        return 0
    with path.open() as f:
        return max(0, sum(1 for _ in f) - 1)


def start(out: Path) -> subprocess.Popen:
    """`hapc rig` in a process group of its own (with the simulated legs' process), as a
    terminal starts a command."""
    scenario = tolerant_rig_scenario(out.parent)
    return subprocess.Popen([*HAPC, "rig", str(scenario), "--duration", "60", "--out",
                             str(out), "--quiet", "--no-view"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)


def wait_for_rows(out: Path, rows: int, process: subprocess.Popen, timeout_s: float = 60.0):
    deadline = time.monotonic() + timeout_s
    while rows_in(out / "ticks.csv") < rows:
        assert process.poll() is None, process.communicate()
        assert time.monotonic() < deadline, "the session did not start recording"
        time.sleep(0.05)


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_a_stop_signal_ends_the_session_cleanly(tmp_path, signum):
    out = tmp_path / "session"
    process = start(out)
    wait_for_rows(out, 150, process)
    os.killpg(process.pid, signum)  # the whole group, as a terminal's Ctrl-C
    stdout, stderr = process.communicate(timeout=30)
    assert process.returncode == 3, stderr  # the operator's stop
    assert "Traceback" not in stderr  # nor from the simulated legs' process
    summary = json.loads((out / "summary.json").read_text())
    rig = summary["rig"]
    assert rig["ended"].startswith("safe state after operator_stop: operator stop (")
    assert rig["outcome"] == "operator_stop"
    assert signal.Signals(signum).name in rig["faults"][0]["message"]
    assert rig["stop_signal_to_safe_state_ms"] < 100.0  # Ll_stop written, exo motor-stopped
    steps = {s["step"]: s for s in rig["shutdown"]}
    assert steps["Ll_stop"]["started_after_ms"] < 100.0 and steps["Ll_stop"]["error"] is None
    assert list(steps) == ["Ll_stop", "exo motor-stopped", "close devices"]
    assert "late ticks " in stdout and "session ended: safe state after operator_stop" in stdout
    assert "stopping at " in stderr and "writing results" in stdout
    assert (out / "fig3_adaptation.png").is_file() and (out / "animation.html").is_file()


def test_ctrl_c_while_the_results_are_written_does_not_lose_them(tmp_path):
    out = tmp_path / "session"
    process = subprocess.Popen([*HAPC, "rig", str(tolerant_rig_scenario(tmp_path)), "--duration",
                                "2", "--out", str(out), "--quiet", "--no-view"],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    for line in process.stdout:  # "writing results…" is flushed the moment writing starts
        if line.startswith("writing results"):
            break
    process.send_signal(signal.SIGINT)
    process.send_signal(signal.SIGINT)
    rest, stderr = process.communicate(timeout=120)
    assert process.returncode == 0, stderr  # the session had completed its duration
    assert "Traceback" not in stderr and "session ended: completed" in rest
    for name in ("summary.json", "fig3_adaptation.png", "rig_session.png", "animation.html"):
        assert (out / name).is_file(), name
    assert not (out / "INCOMPLETE").exists()


def test_sigkill_loses_at_most_the_last_second_and_report_remakes_the_rest(tmp_path, capsys):
    out = tmp_path / "session"
    process = start(out)
    wait_for_rows(out, 100, process)
    time.sleep(2.0)
    process.kill()
    killed = time.monotonic()
    process.communicate(timeout=30)
    with (out / "ticks.csv").open(newline="") as f:
        lines = list(csv.reader(f))
    header, rows = lines[0], lines[1:]
    complete = [r for r in rows if len(r) == len(header)]
    assert len(complete) >= len(rows) - 1  # at most a partial last line
    last_t = float(complete[-1][header.index("time")])
    # ≥ 3 s ran (1 s of rows seen, then 2 s); at most ~1 s of them may be missing
    assert last_t >= 3.0 - 1.0 - 0.3, last_t
    assert not (out / "summary.json").exists() and not (out / "animation.html").exists()
    assert time.monotonic() - killed < 30
    assert main(["report", str(out)]) == 0
    assert (out / "animation.html").is_file()  # remade from ticks.csv, as the figures
    summary = json.loads((out / "summary.json").read_text())
    assert summary["whole_run"]["duration_s"] == pytest.approx(len(complete) * 0.01, abs=0.02)
    assert summary["rig"]["ended"].startswith("unknown")
    assert (out / "fig3_adaptation.png").is_file() and (out / "path.png").is_file()


@pytest.mark.parametrize(("args", "message"), [
    (["--inject", "bogus@1"], "--inject bogus@1: must be KIND@SECONDS"),
    (["--inject", "exo-silence@-1"], "SECONDS >= 0"),
    (["--duration", "-3"], "argument --duration: must be a finite number in [0.1, 86400] s"),
    (["--emulate", "stimulator", "--inject", "exo-silence@1"], "needs an emulated exo"),
    (["--inject", "electrode:4@1"], "--inject electrode:4: the scenario has 4 channels "
                                    "(electrode:0 to electrode:3)"),
    (["--stimulator-port", "/dev/ttyUSB0"], "--stimulator-port: the stimulator is emulated "
     "(the scenario's rig.emulate), so it would not be used; drop it, or emulate only the exo "
     "(--emulate exo)"),
    (["--emulate", "--can-channel", "can0"], "--can-channel: the exo is emulated (--emulate)"),
    (["--emulate", "exo", "--can-channel", "can0"], "--can-channel: the exo is emulated"),
])
def test_bad_arguments_are_refused_before_anything_opens(tmp_path, capsys, args, message):
    out = tmp_path / "never"
    assert main(["rig", "rig_emulated", "--out", str(out), *args]) == 2
    assert message in capsys.readouterr().err
    assert not out.exists()


@pytest.mark.parametrize("flag", [["--inject", "stall:5@1"], ["--out", "x"], ["--force"],
                                  ["--quiet"], ["--no-view"], ["--no-animation"]])
def test_check_refuses_the_flags_of_a_session(capsys, flag):
    assert main(["rig", "check", "rig_emulated", *flag]) == 2
    assert f"{flag[0]}: hapc rig check runs no session" in capsys.readouterr().err


def test_a_bad_rig_block_names_the_file_and_field(tmp_path, capsys):
    from hapc_drake.config.data_files import scenarios_dir

    text = (scenarios_dir() / "rig_emulated.yaml").read_text()
    bad = tmp_path / "bad.yaml"
    bad.write_text(text.replace("channel_map: [0, 1, 2, 3]", "channel_map: [0, 1, 1, 3]"))
    assert main(["rig", str(bad), "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err
    assert f"{bad}: field 'rig.stimulator.channel_map': must be one distinct device channel" in err
    over = tmp_path / "over.yaml"
    over.write_text(text.replace("current_ma: 25.0", "current_ma: 60.0"))
    assert main(["rig", str(over), "--out", str(tmp_path / "y")]) == 2
    assert "field 'rig.stimulator.current_ma': must be in (0, current_cap_ma = 40.0] mA" in \
        capsys.readouterr().err


def test_a_missing_stimulator_port_is_a_clear_error(tmp_path, capsys):
    assert main(["rig", "rig_emulated", "--emulate", "exo", "--stimulator-port",
                 str(tmp_path / "ttyUSB9"), "--out", str(tmp_path / "x"), "--quiet"]) == 2
    assert "cannot open serial port" in capsys.readouterr().err


def test_report_refuses_a_folder_that_is_not_a_session(tmp_path, capsys):
    assert main(["report", str(tmp_path)]) == 2
    assert "not a rig session folder" in capsys.readouterr().err
