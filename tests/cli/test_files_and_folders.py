"""Files and folders, run as the user runs `hapc`: a bad output path is refused before the long
work in one `hapc: error:` line naming it (exit code 2, nothing touched); a results folder is
claimed by one run and marked INCOMPLETE until it is whole; progress stays readable in a log."""

import csv
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path

import pytest

from hapc_drake.cli.main import main
from hapc_drake.config.data_files import models_dir, scenarios_dir
from tests.helpers import tolerant_rig_scenario

HAPC = [sys.executable, "-m", "hapc_drake.cli"]
ENV = {**os.environ, "OPENBLAS_NUM_THREADS": "1"}
PILOT = models_dir() / "subjects" / "pilot.yaml"
SIM_FILES = {"ticks.csv", "cycles.csv", "summary.json", "scenario.yaml", "subject.yaml",
             "motion.mot", "controls.sto", "fig3_adaptation.png", "path.png", "joints.png",
             "animation.html"}
AS_ROOT = os.geteuid() == 0


def hapc(*args: object, cwd: Path | None = None) -> subprocess.CompletedProcess:
    """Run `hapc ARGS` to its end, capturing stdout and stderr."""
    return subprocess.run([*HAPC, *map(str, args)], capture_output=True, text=True, env=ENV,
                          cwd=cwd, timeout=600)


def start(*args: object) -> subprocess.Popen:
    """Start `hapc ARGS` with stdout and stderr to pipes (not a terminal)."""
    return subprocess.Popen([*HAPC, *map(str, args)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=ENV)


def snapshot(folder: Path) -> dict[str, tuple[bytes, int] | str]:
    """Every entry below `folder`: a file's bytes and mtime, a link's target, a folder's mode."""
    state: dict[str, tuple[bytes, int] | str] = {}
    for p in sorted(folder.rglob("*")):
        key = str(p.relative_to(folder))
        if p.is_symlink():
            state[key] = f"-> {os.readlink(p)}"
        elif p.is_dir():
            state[key] = f"dir {p.stat().st_mode:o}"
        elif os.access(p, os.R_OK):
            state[key] = (p.read_bytes(), p.stat().st_mtime_ns)
        else:
            state[key] = f"unreadable {p.stat().st_mtime_ns}"
    return state


def assert_refused(result: subprocess.CompletedProcess, path: object, words: str) -> None:
    """Exit code 2, one `hapc: error:` line naming `path` and saying `words`, no traceback,
    and nothing on stdout: refused before any work began."""
    errors = [line for line in result.stderr.splitlines() if line.startswith("hapc: error:")]
    assert result.returncode == 2, result.stderr
    assert len(errors) == 1 and str(path) in errors[0] and words in errors[0], result.stderr
    assert "Traceback" not in result.stderr
    assert result.stdout == ""


def rows_in(path: Path) -> int:
    """Data rows of a CSV file (0 if absent)."""
    if not path.is_file():
        return 0
    with path.open() as f:
        return max(0, sum(1 for _ in f) - 1)


@pytest.fixture(scope="module")
def recording(tmp_path_factory) -> Path:
    """A short synthetic recording of the pilot's hamstrings_r (a shorter staircase, 50 Hz)."""
    folder = tmp_path_factory.mktemp("recording")
    assert hapc("protocol", "identify", "--out", folder / "sched.csv", "--step-us", "100",
                "--rate-hz", "50").returncode == 0
    rec = folder / "rec.csv"
    done = hapc("identify", "--synthetic", rec, "--muscle", "hamstrings_r", "--schedule",
                folder / "sched.csv", "--seed", "3")
    assert done.returncode == 0, done.stderr
    return rec


@pytest.fixture
def read_only(tmp_path):
    """Makes a path read-only (chmod a-w) and gives the write permission back at teardown."""
    made: list[Path] = []

    def make(path: Path, mode: int = 0o555) -> Path:
        path.chmod(mode)
        made.append(path)
        return path

    yield make
    for path in reversed(made):
        path.chmod(0o755)


# Each case: (tmp folder, recording copy, read_only) -> (argv, cwd, the path named, words).
Case = Callable[[Path, Path, Callable], tuple[list, Path | None, object, str]]


def _file(tmp: Path) -> Path:
    (tmp / "notes.txt").write_text("a file\n")
    return tmp / "notes.txt"


def _folder(tmp: Path, name: str = "adir") -> Path:
    (tmp / name).mkdir()
    return tmp / name


SIMULATE = ["simulate", "high_low_error", "--duration", "0.2", "--quiet"]
IDENTIFY = ["--muscle", "hamstrings_r", "--starts", "1"]
CASES: dict[str, Case] = {
    "simulate --out under a file": lambda t, r, ro: (
        [*SIMULATE, "--out", _file(t) / "run"], None, t / "notes.txt", "is a file, not a folder"),
    "simulate --out in a read-only folder": lambda t, r, ro: (
        [*SIMULATE, "--out", ro(_folder(t)) / "run"], None, t / "adir", "read-only"),
    "simulate --out a read-only empty folder": lambda t, r, ro: (
        [*SIMULATE, "--out", ro(_folder(t))], None, t / "adir", "read-only"),
    "simulate --out with .. out of the current folder": lambda t, r, ro: (
        [*SIMULATE, "--out", "../escaped"], _folder(t, "work"), "../escaped",
        "'..' leads out of the current folder"),
    "protocol identify --out a folder": lambda t, r, ro: (
        ["protocol", "identify", "--out", _folder(t), "--force"], None, t / "adir",
        "is a folder"),
    "protocol identify --out in a read-only folder": lambda t, r, ro: (
        ["protocol", "identify", "--out", ro(_folder(t)) / "s.csv"], None, t / "adir",
        "read-only"),
    "bench --out a folder": lambda t, r, ro: (
        ["bench", "--quick", "--out", _folder(t, "b.json")], None, t / "b.json", "is a folder"),
    "bench --out under a file": lambda t, r, ro: (
        ["bench", "--quick", "--out", _file(t) / "b.json"], None, t / "notes.txt",
        "is a file, not a folder"),
    "identify --synthetic RECORDING a folder": lambda t, r, ro: (
        ["identify", "--synthetic", _folder(t), "--muscle", "hamstrings_r", "--force"], None,
        t / "adir", "is a folder"),
    "identify --figure a folder": lambda t, r, ro: (
        ["identify", r, *IDENTIFY, "--subject", t / "s.yaml", "--figure", _folder(t)], None,
        t / "adir", "is a folder"),
    "identify a read-only subject file": lambda t, r, ro: (
        ["identify", r, *IDENTIFY, "--subject", ro(_pilot(t), 0o444)], None, t / "pilot.yaml",
        "read-only"),
    "identify a subject file in a read-only folder": lambda t, r, ro: (
        ["identify", r, *IDENTIFY, "--subject", ro(_folder(t)) / "s.yaml"], None, t / "adir",
        "read-only"),
    "identify a recording that is a folder": lambda t, r, ro: (
        ["identify", _folder(t, "rec.csv"), *IDENTIFY, "--subject", t / "s.yaml"], None,
        t / "rec.csv", "is a folder"),
    "identify a recording that is not UTF-8": lambda t, r, ro: (
        ["identify", _latin1(t), *IDENTIFY, "--subject", t / "s.yaml"], None, t / "latin1.csv",
        "not UTF-8 text (byte 0xb5 on line 1)"),
}


def _pilot(tmp: Path) -> Path:
    shutil.copy(PILOT, tmp / "pilot.yaml")
    return tmp / "pilot.yaml"


def _latin1(tmp: Path) -> Path:
    (tmp / "latin1.csv").write_bytes("time,pulse_width (µs),force\n0,0,0\n".encode("latin-1"))
    return tmp / "latin1.csv"


@pytest.mark.parametrize("case", list(CASES))
def test_a_bad_path_is_refused_before_the_work_and_nothing_is_touched(
        tmp_path, recording, read_only, case):
    rec = tmp_path / "rec-copy.csv"
    shutil.copy(recording, rec)
    argv, cwd, named, words = CASES[case](tmp_path, rec, read_only)
    before = snapshot(tmp_path)
    assert_refused(hapc(*argv, cwd=cwd), named, words)
    assert snapshot(tmp_path) == before


@pytest.mark.skipif(AS_ROOT, reason="root reads a file whatever its mode")
def test_an_unreadable_recording_is_refused(tmp_path, recording, read_only):
    rec = tmp_path / "rec.csv"
    shutil.copy(recording, rec)
    read_only(rec, 0o000)
    before = snapshot(tmp_path)
    assert_refused(hapc("identify", rec, *IDENTIFY, "--subject", tmp_path / "s.yaml"), rec,
                   "cannot be read")
    assert snapshot(tmp_path) == before


def test_an_unreadable_recording_is_a_recording_error(tmp_path, monkeypatch):
    """The same in-process, where it can be made unreadable even as root."""
    from hapc_drake.identification.recording import RecordingError, read_recording

    rec = tmp_path / "rec.csv"
    rec.write_text("time,pulse_width,force\n0,0,0\n0.01,0,0\n")

    def denied(self: Path) -> bytes:
        raise PermissionError(13, "Permission denied", str(self))

    monkeypatch.setattr(Path, "read_bytes", denied)
    with pytest.raises(RecordingError, match=f"{rec}: cannot be read: Permission denied"):
        read_recording(rec)


def test_a_symlinked_subject_file_is_written_through(tmp_path, recording):
    real = tmp_path / "subjects" / "me.yaml"
    real.parent.mkdir()
    shutil.copy(PILOT, real)
    real.chmod(0o640)
    link = tmp_path / "me.yaml"
    link.symlink_to(Path("subjects") / "me.yaml")
    old = real.read_bytes()
    done = hapc("identify", recording, *IDENTIFY, "--subject", link, "--figure",
                tmp_path / "fit.png")
    assert done.returncode == 0, done.stderr
    assert link.is_symlink() and os.readlink(link) == str(Path("subjects") / "me.yaml")
    assert real.read_bytes() != old and b"hapc identify wrote muscles.hamstrings_r" in \
        real.read_bytes()
    assert real.stat().st_mode & 0o777 == 0o640
    (backup,) = real.parent.glob("me.yaml.bak*")  # beside the real file, not the link
    assert backup.name == "me.yaml.bak"
    assert backup.read_bytes() == old
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fit.png", "me.yaml", "subjects"]


def test_a_scenario_name_cannot_steer_the_default_folder_out_of_results(tmp_path):
    text = (scenarios_dir() / "high_low_error.yaml").read_text()
    evil = tmp_path / "evil.yaml"
    evil.write_text(text.replace("name: high_low_error", "name: ../../x"))
    work = tmp_path / "a" / "work"
    work.mkdir(parents=True)
    done = hapc("simulate", evil, "--duration", "0.2", "--quiet", cwd=work)
    assert done.returncode == 0, done.stderr
    (folder,) = (work / "results").iterdir()
    assert folder.name.startswith("__.._x-")
    assert {p.name for p in folder.iterdir()} == SIM_FILES
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a", "evil.yaml"]
    assert [p.name for p in (tmp_path / "a").iterdir()] == ["work"]
    assert [p.name for p in work.iterdir()] == ["results"]


def test_two_runs_into_the_same_out_one_wins_one_is_refused(tmp_path):
    out = tmp_path / "same"
    runs = [start("simulate", "high_low_error", "--duration", "2", "--quiet", "--out", out)
            for _ in range(2)]
    results = [(p, *p.communicate(timeout=600)) for p in runs]
    codes = sorted(p.returncode for p, _, _ in results)
    assert codes == [0, 2], [err for _, _, err in results]
    (loser,) = [(out_, err) for p, out_, err in results if p.returncode == 2]
    assert_refused(subprocess.CompletedProcess([], 2, *loser), out, "--out")
    assert {p.name for p in out.iterdir()} == SIM_FILES  # whole, and no INCOMPLETE left
    assert rows_in(out / "ticks.csv") == pytest.approx(200, abs=2)


def read_until(process: subprocess.Popen, text: str, timeout_s: float = 300.0) -> list[str]:
    """stderr lines of `process` up to the first containing `text` (killed after timeout_s)."""
    watchdog = threading.Timer(timeout_s, process.kill)
    watchdog.start()
    lines = []
    try:
        for line in process.stderr:
            lines.append(line)
            if text in line:
                return lines
    finally:
        watchdog.cancel()
    raise AssertionError(f"`{text}` never came on stderr: {''.join(lines)}")


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_an_interrupted_run_stays_marked_and_a_rerun_needs_force(tmp_path, signum):
    out = tmp_path / "run"
    process = start("simulate", "high_low_error", "--duration", "600", "--out", out)
    read_until(process, "simulating")  # the simulation is under way
    process.send_signal(signum)
    _, err = process.communicate(timeout=120)
    assert process.returncode == (130 if signum == signal.SIGINT else -signum), err
    marker = (out / "INCOMPLETE").read_text()
    assert "command: hapc simulate" in marker and f"pid: {process.pid}" in marker
    assert "started: " in marker
    before = snapshot(out)
    again = ["simulate", "high_low_error", "--duration", "0.2", "--quiet", "--out", out]
    assert_refused(hapc(*again), out, "holds an unfinished run")
    assert snapshot(out) == before
    forced = hapc(*again, "--force")
    assert forced.returncode == 0, forced.stderr
    assert {p.name for p in out.iterdir()} == SIM_FILES
    (aside,) = tmp_path.glob("run.old-*")
    assert snapshot(aside) == before  # renamed, marker and all: never deleted


def test_progress_in_a_log_is_a_few_plain_lines(tmp_path):
    done = hapc("simulate", "high_low_error", "--duration", "30", "--out", tmp_path / "run")
    assert done.returncode == 0, done.stderr
    progress = [line for line in done.stderr.splitlines() if "simulating" in line]
    assert "\r" not in done.stderr
    assert 1 <= len(progress) <= 12 and progress[-1].strip().startswith("simulating 100%")


@pytest.mark.timing  # a rig session, or a run paced to the wall clock
def test_a_killed_rig_session_stays_marked_and_report_says_so(tmp_path, capsys):
    out = tmp_path / "session"
    scenario = tolerant_rig_scenario(tmp_path)
    process = start("rig", scenario, "--duration", "60", "--no-view", "--out", out)
    deadline = time.monotonic() + 120
    while rows_in(out / "ticks.csv") < 100:
        assert process.poll() is None, process.communicate()
        assert time.monotonic() < deadline, "the session did not start recording"
        time.sleep(0.05)
    assert main(["report", str(out)]) == 2  # in-process: no load on the session's cores
    assert "the session is still running (hapc rig, pid" in capsys.readouterr().err
    time.sleep(max(0.0, 6.0 - 0.01 * rows_in(out / "ticks.csv")))  # ≥ 6 s: two status lines
    process.kill()
    _, err = process.communicate(timeout=60)
    assert "\r" not in err
    status = [line for line in err.splitlines() if line.startswith("  t ")]
    assert 1 <= len(status) <= 3, err
    assert (out / "INCOMPLETE").is_file() and not (out / "summary.json").exists()
    report = hapc("report", out)
    assert report.returncode == 0, report.stderr
    assert f"session interrupted: {out / 'INCOMPLETE'} is there (hapc rig, pid {process.pid}" \
        in report.stdout
    assert (out / "INCOMPLETE").is_file() and (out / "summary.json").is_file()
    # A rerun into it needs --force, which keeps the session aside; a whole session is unmarked.
    quick = ("--duration", "1", "--quiet", "--no-view")
    assert_refused(hapc("rig", scenario, *quick, "--out", out), out, "holds an unfinished run")
    rerun = hapc("rig", scenario, *quick, "--out", out, "--force")
    assert rerun.returncode == 0, rerun.stderr
    assert not (out / "INCOMPLETE").exists() and (out / "summary.json").is_file()
    (aside,) = tmp_path.glob("session.old-*")
    assert (aside / "INCOMPLETE").is_file()
    with (aside / "ticks.csv").open(newline="") as f:
        assert next(csv.reader(f))[0] == "time"
