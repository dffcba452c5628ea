"""`hapc sweep` as a user runs it: on a LocalCluster and against a separately started Dask
scheduler and worker, a case's numbers equal `hapc simulate` of its resolved scenario, one
failing case does not stop the others, and --resume runs only what is missing."""

import csv
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from hapc_drake.cli.common import INCOMPLETE
from hapc_drake.cli.main import main

SPEC = """name: tiny
scenario: high_low_error
duration_s: 3
variants: [HAPC, FPC]
grid:
  controller.phi_e: [0.9, 0.98]
"""


def rows(out: Path) -> list[dict]:
    with (out / "cases.csv").open(newline="") as f:
        return list(csv.DictReader(f))


@pytest.fixture(scope="module")
def swept(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("sweep")
    (tmp / "tiny.yaml").write_text(SPEC)
    out = tmp / "out"
    assert main(["sweep", str(tmp / "tiny.yaml"), "--out", str(out), "--workers", "2",
                 "--quiet"]) == 0
    return tmp, out


def test_every_case_is_written_and_tabled(swept):
    _, out = swept
    table = rows(out)
    assert [r["case"] for r in table] == ["c0001", "c0002", "c0003", "c0004"]
    assert [(r["controller.phi_e"], r["variant"]) for r in table] == [
        ("0.9", "HAPC"), ("0.9", "FPC"), ("0.98", "HAPC"), ("0.98", "FPC")]
    assert all(r["status"] == "ok" and r["seed"] == "" for r in table)
    assert float(table[1]["rms_exo_torque_nm"]) == 0.0  # FPC: no robot
    assert float(table[0]["rms_exo_torque_nm"]) > 0.0
    for column in ("high_error.rms_tracking_error_deg", "right_knee.rms_exo_torque_nm",
                   "quadriceps_r.rms_stimulation_us"):
        assert column in table[0]
    assert not (out / INCOMPLETE).exists()
    assert (out / "sweep.yaml").is_file() and (out / "sweep_rms_exo_torque_nm.png").is_file()


def test_a_case_equals_hapc_simulate_of_its_scenario(swept, tmp_path):
    _, out = swept
    assert main(["simulate", str(out / "cases" / "c0003" / "scenario.yaml"), "--out",
                 str(tmp_path / "sim"), "--quiet"]) == 0
    case = json.loads((out / "cases" / "c0003" / "summary.json").read_text())
    alone = json.loads((tmp_path / "sim" / "summary.json").read_text())
    for key in ("scenario", "variant", "cycles_completed", "whole_run", "behaviours"):
        assert case[key] == alone[key], key


def test_resume_runs_only_the_missing_cases(swept, tmp_path, capsys):
    tmp, out = swept
    copy = tmp_path / "copy"
    shutil.copytree(out, copy)
    before = json.loads((copy / "cases" / "c0002" / "summary.json").read_text())
    (copy / "cases" / "c0002" / "summary.json").unlink()
    (copy / INCOMPLETE).write_text("command: hapc sweep\npid: 999999999\nhost: "
                                   f"{socket.gethostname()}\nstarted: earlier\n")
    capsys.readouterr()
    assert main(["sweep", str(tmp / "tiny.yaml"), "--out", str(copy), "--resume",
                 "--workers", "1", "--quiet"]) == 0
    assert "4 cases, 1 to run" in capsys.readouterr().out
    again = json.loads((copy / "cases" / "c0002" / "summary.json").read_text())
    before.pop("wall_time_s"), again.pop("wall_time_s")
    assert again == before  # the same numbers
    assert rows(copy) == rows(out) and not (copy / INCOMPLETE).exists()
    # another spec into the same folder is refused
    (tmp_path / "other.yaml").write_text(SPEC.replace("[0.9, 0.98]", "[0.9, 0.97]"))
    assert main(["sweep", str(tmp_path / "other.yaml"), "--out", str(copy), "--resume"]) == 2


def test_a_failing_case_is_recorded_and_the_others_go_on(tmp_path):
    from hapc_drake.sweeping.runner import connect, run_cases
    from hapc_drake.sweeping.spec import load_sweep

    (tmp_path / "tiny.yaml").write_text(SPEC)
    cases = load_sweep(str(tmp_path / "tiny.yaml")).cases
    (tmp_path / "taken").mkdir()  # the second case's results folder exists: it must fail
    jobs = [(c.id, c.loaded, str(tmp_path / ("taken" if c.id == "c0002" else c.id)))
            for c in cases]
    results = []
    cluster = connect(None, 1)
    try:
        run_cases(cluster, jobs, results.append)
    finally:
        cluster.close()
    by_case = {r.case: r for r in results}
    assert set(by_case) == {"c0001", "c0002", "c0003", "c0004"}
    assert by_case["c0002"].summary is None and "FileExistsError" in by_case["c0002"].error
    assert all(by_case[c].summary is not None for c in ("c0001", "c0003", "c0004"))
    assert (tmp_path / "c0004" / "ticks.csv").is_file()  # --keep-results wrote the folder
    assert (tmp_path / "c0004" / "animation.html").is_file()  # the whole folder


def test_ctrl_c_at_the_terminal_stops_the_sweep_without_a_worker_traceback(tmp_path):
    # A terminal's Ctrl-C reaches the whole process group: the workers as well as hapc.
    spec = tmp_path / "long.yaml"
    spec.write_text(SPEC.replace("duration_s: 3", "duration_s: 60"))
    out = tmp_path / "out"
    process = subprocess.Popen([sys.executable, "-m", "hapc_drake.cli", "sweep", str(spec),
                                "--out", str(out), "--workers", "2"], stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        for line in process.stderr:  # the progress line: the workers are running cases
            if line.lstrip().startswith("cases "):
                break
        os.killpg(process.pid, signal.SIGINT)
        _, err = process.communicate(timeout=120)
    finally:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGKILL)
    assert process.returncode == 130, err
    assert "Traceback" not in err and "KeyboardInterrupt" not in err, err
    assert "interrupted" in err and (out / INCOMPLETE).exists()


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_the_same_spec_runs_on_a_separately_started_scheduler(swept, tmp_path):
    tmp, out = swept
    dask = Path(sys.executable).with_name("dask")
    if not dask.is_file():
        pytest.skip("the dask command line is not installed beside this Python")
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1"}
    quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL, "env": env}
    scheduler = subprocess.Popen([str(dask), "scheduler", "--host", "127.0.0.1", "--port",
                                  str(port), "--no-dashboard"], **quiet)
    worker = subprocess.Popen([str(dask), "worker", address, "--nworkers", "1", "--nthreads",
                               "1", "--no-dashboard"], **quiet)
    try:
        from distributed import Client

        with Client(address, timeout="60s") as client:
            client.wait_for_workers(1, timeout=120)
        started = time.perf_counter()
        assert main(["sweep", str(tmp / "tiny.yaml"), "--scheduler", address, "--out",
                     str(tmp_path / "remote"), "--quiet"]) == 0
        assert time.perf_counter() - started < 300
    finally:
        for p in (worker, scheduler):
            p.terminate()
            p.wait(timeout=30)
    assert rows(tmp_path / "remote") == rows(out)  # the same numbers, case by case
