"""`hapc compare` stops when told: Ctrl-C and SIGTERM end it and its workers within seconds,
saying what was done (exit 130 / 143), the folders cut short stay marked INCOMPLETE, workers
whose main process was SIGKILLed exit by themselves, and --jobs says the workers it used.
Each test runs the real command as a subprocess in its own session (its signals reach no one
else) and follows its processes through /proc."""

import os
import re
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import pytest

from tests.helpers import short_scenario

VARIANTS = ["HAPC", "HPC", "EPC", "FPC"]
STARTUP_S = 240.0  # the longest wait for a run to reach a state (a slow, busy machine)
PROMPT_S = 5.0  # an interrupted run must have exited within this after the signal
ORPHAN_S = 10.0  # workers whose main process was killed must be gone within this

pytestmark = pytest.mark.skipif(not Path("/proc/self/stat").is_file(),
                                reason="follows the processes through /proc (Linux)")


@pytest.fixture(scope="module")
def long_scenario(tmp_path_factory) -> Path:
    """The four variants with 2 × 100 cycles each: several seconds per variant."""
    return short_scenario(tmp_path_factory.mktemp("long"), cycles=100)


def start_compare(scenario: Path, out: Path, *args: str) -> subprocess.Popen:
    """`python -m hapc_drake.cli compare SCENARIO --out OUT ARGS`, in a session of its own."""
    return subprocess.Popen(
        [sys.executable, "-m", "hapc_drake.cli", "compare", str(scenario), "--out", str(out),
         *args], env={**os.environ, "OPENBLAS_NUM_THREADS": "1"}, cwd=out.parent,
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)


def stat(pid: int) -> list[str] | None:
    """The fields of /proc/PID/stat after the command name (state first), or None if gone."""
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except (FileNotFoundError, ProcessLookupError):
        return None
    return text.rsplit(")", 1)[1].split()


def children(parent: int) -> dict[int, str]:
    """The processes whose parent is `parent`: their start times (told from a reused pid)."""
    found = {}
    for entry in Path("/proc").iterdir():
        fields = stat(int(entry.name)) if entry.name.isdigit() else None
        if fields is not None and int(fields[1]) == parent:
            found[int(entry.name)] = fields[19]
    return found


def alive(processes: dict[int, str]) -> list[int]:
    """Those of `processes` (pid: start time) still running (a zombie has ended)."""
    return [pid for pid, started in processes.items()
            if (fields := stat(pid)) is not None and fields[0] != "Z" and fields[19] == started]


def workers(parent: int) -> dict[int, str]:
    """The spawned worker processes of `parent`."""
    found = {}
    for pid, started in children(parent).items():
        try:
            if b"spawn_main" in Path(f"/proc/{pid}/cmdline").read_bytes():
                found[pid] = started
        except FileNotFoundError:
            continue
    return found


def wait_for(what: str, condition: Callable[[], bool], proc: subprocess.Popen) -> None:
    """Poll `condition` until true; fail if the run ended first or it takes STARTUP_S."""
    deadline = time.monotonic() + STARTUP_S
    while not condition():
        if proc.poll() is not None:
            out, err = proc.communicate()
            pytest.fail(f"the run ended (exit {proc.returncode}) before {what}:\n{out}\n{err}")
        if time.monotonic() > deadline:
            proc.kill()
            pytest.fail(f"no {what} after {STARTUP_S:g} s")
        time.sleep(0.05)


def finished(out: Path) -> str | None:
    """The first variant whose folder is complete (written, its INCOMPLETE marker removed)."""
    return next((v for v in VARIANTS if (out / v / "summary.json").is_file()
                 and not (out / v / "INCOMPLETE").exists()), None)


def being_written(out: Path) -> str | None:
    """The first variant whose folder is there but not yet complete."""
    return next((v for v in VARIANTS if (out / v / "INCOMPLETE").is_file()), None)


def stop_and_check(proc: subprocess.Popen, send: Callable[[], None], code: int) -> str:
    """Send a signal with `send`; check the run exits with `code` within PROMPT_S, leaving no
    process behind; returns its stderr."""
    wait_for("two workers running", lambda: len(workers(proc.pid)) == 2, proc)
    spawned = children(proc.pid)  # the workers and multiprocessing's resource tracker
    sent = time.monotonic()
    send()
    _, err = proc.communicate(timeout=60)
    took = time.monotonic() - sent
    assert proc.returncode == code, err
    assert took < PROMPT_S, f"took {took:.1f} s to stop"
    deadline = time.monotonic() + PROMPT_S
    while alive(spawned) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not alive(spawned), f"left behind: {alive(spawned)}"
    return err


def states(err: str, signame: str) -> dict[str, str]:
    """Each variant's state in the interruption message: done, stopped, marked (stopped, its
    folder marked INCOMPLETE) or not started; checks that every variant is said once."""
    line = next(x for x in err.splitlines() if x.startswith(f"hapc: interrupted by {signame}: "))
    names = r"(\w+(?:, \w+)*(?: and \w+)?)"
    said = {}
    for group, state in ((rf": {names} done", "done"), (rf"{names} not started", "not started")):
        if found := re.search(group, line):
            said.update(dict.fromkeys(re.split(r", | and ", found[1]), state))
    for variant, marked in re.findall(r"(\w+) stopped at \d+%( \(\w+/ marked INCOMPLETE\))?",
                                      line):
        said[variant] = "marked" if marked else "stopped"
    assert sorted(said) == sorted(VARIANTS), line
    return said


def check_folders(out: Path, said: dict[str, str]) -> None:
    """Only the variants said done look complete; the run's folder stays marked."""
    for variant, state in said.items():
        folder = out / variant
        if state == "done":
            assert (folder / "summary.json").is_file() and not (folder / "INCOMPLETE").exists()
        elif state == "marked":
            assert "stopped: hapc compare was interrupted" in (folder / "INCOMPLETE").read_text()
        else:
            assert not folder.exists(), f"{variant} was {state} but has a folder"
    assert not (out / "comparison.md").exists()
    assert "stopped: interrupted by" in (out / "INCOMPLETE").read_text()


def test_ctrl_c_stops_the_run_and_its_workers(long_scenario, tmp_path):
    out = tmp_path / "cmp"
    proc = start_compare(long_scenario, out, "--jobs", "2", "--quiet")
    wait_for("a finished variant", lambda: finished(out) is not None, proc)
    time.sleep(1.5)  # the main process hears of it
    done = finished(out)
    # a terminal's Ctrl-C goes to the whole process group, workers included
    err = stop_and_check(proc, lambda: os.killpg(proc.pid, signal.SIGINT), 130)
    said = states(err, "SIGINT")
    assert said[done] == "done" and set(said.values()) != {"done"}, err
    check_folders(out, said)
    assert "Traceback" not in err


def test_sigterm_stops_the_run_and_marks_the_folder_being_written(long_scenario, tmp_path):
    out = tmp_path / "cmp"
    proc = start_compare(long_scenario, out, "--jobs", "2", "--quiet")
    wait_for("a variant folder", lambda: being_written(out) is not None, proc)
    writing = being_written(out)
    err = stop_and_check(proc, lambda: os.kill(proc.pid, signal.SIGTERM), 143)
    said = states(err, "SIGTERM")
    assert said[writing] == "marked" and said["EPC"] == said["FPC"] == "not started", err
    assert f"{writing}/ marked INCOMPLETE" in err and "EPC and FPC not started" in err
    check_folders(out, said)
    assert "Traceback" not in err


def test_workers_exit_when_the_main_process_is_killed(long_scenario, tmp_path):
    out = tmp_path / "cmp"
    proc = start_compare(long_scenario, out, "--jobs", "2", "--quiet")
    # one worker writes its folder (it sends nothing then), the other simulates
    wait_for("a variant folder", lambda: being_written(out) is not None, proc)
    writing = being_written(out)
    wait_for("two workers running", lambda: len(workers(proc.pid)) == 2, proc)
    spawned = children(proc.pid)
    proc.kill()
    killed = time.monotonic()
    proc.wait(timeout=60)
    while alive(spawned) and time.monotonic() - killed < ORPHAN_S:
        time.sleep(0.1)
    assert not alive(spawned), f"still running {ORPHAN_S:g} s after: {alive(spawned)}"
    assert not (out / writing / "joints.png").exists()  # it stopped, not finished its folder
    _, err = proc.communicate(timeout=60)  # the workers shared its stderr: they said nothing
    assert "Traceback" not in err


def test_jobs_says_the_workers_used_and_progress_off_a_terminal(tmp_path):
    scenario = short_scenario(tmp_path, cycles=1, variants="[HAPC, FPC]")
    out = tmp_path / "cmp"
    proc = start_compare(scenario, out, "--jobs", "1000")
    printed, err = proc.communicate(timeout=600)
    assert proc.returncode == 0, err
    cpus = len(os.sched_getaffinity(0))
    assert f"with {min(2, cpus)} worker(s) (asked for 1000; 2 variants, {cpus} CPUs)" in printed
    # stderr is a pipe: plain lines at most every 10 % of the whole, no carriage returns
    assert "\r" not in err
    progress = [x for x in err.splitlines() if re.match(r"\s+\d+%: HAPC", x)]
    assert 1 <= len(progress) <= 10 and progress[-1].lstrip().startswith("100%"), err
    assert not list(out.rglob("INCOMPLETE"))
