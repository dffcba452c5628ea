"""Never follow a link out: every command that writes into (or serves from) a folder it did not
just create — `hapc plot`, `hapc report`, `hapc sweep --resume [--keep-results]`, `hapc replay`
— refuses a symbolic link that leads out of that folder before it writes anything, and the
folder-related error paths (`--out . --force`, over-long names, damaged --resume folders, a
damaged rig summary.json, a simulation folder given to `hapc report`, an all-NaN ticks.csv)
end in one `hapc: error:` line naming the path, exit code 2, no traceback, and nothing changed:
neither the link's target nor the folder's other files (bytes and mtimes compared). A
recording's file name with a newline cannot break the subject file it is quoted into; `hapc
replay` serves only a regular file inside DIR, to requests for its own address (Host).

Each case of the battery is a `hapc` subprocess, as a user runs it; they are set up first and
then run side by side (they are independent). Further variants of a case (IN_PROCESS) go
through the same `main` in this process, with the same checks, to keep the file within a
minute on two cores."""

import csv
import http.client
import json
import os
import re
import shutil
import signal
import subprocess
import sys
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import pytest

from hapc_drake.cli.common import UsageError, confined_path, prepare_out, quoted_name
from hapc_drake.cli.main import main

ENV = {**os.environ, "OPENBLAS_NUM_THREADS": "1"}
AT_ONCE = max(2, len(os.sched_getaffinity(0)))  # battery cases run side by side


def hapc(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "hapc_drake.cli", *args], cwd=cwd, env=ENV,
                          capture_output=True, text=True, timeout=180)


def snapshot(*roots: Path) -> dict[str, tuple]:
    """Every file, folder and link below `roots` (links not followed): its bytes (a link: its
    target's name) and mtime; a folder's mtime changes when anything is made or removed in it."""
    state = {}
    for root in roots:
        paths = [root]
        for here, folders, files in os.walk(root):
            paths += [Path(here, name) for name in folders + files]
        for p in paths:
            if p.is_symlink():
                content = ("link", os.readlink(p))
            elif p.is_file():
                content = ("file", p.read_bytes())
            else:
                content = ("folder", None)
            state[str(p)] = (content, p.lstat().st_mtime_ns)
    return state


def refused(done: subprocess.CompletedProcess, *named: object) -> str:
    """The command was refused: exit 2, one `hapc: error:` line naming each of `named`, no
    traceback; returns the line."""
    assert done.returncode == 2, (done.returncode, done.stdout, done.stderr)
    assert "Traceback" not in done.stderr, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("hapc: error: "), done.stderr
    for name in named:
        assert str(name) in lines[0], (name, lines[0])
    return lines[0]


def link_out(link: Path, target: Path, text: str = "not yours to overwrite\n") -> Path:
    """`link` (replacing what was there) → `target`, a file outside holding `text`."""
    target.parent.mkdir(parents=True, exist_ok=True)
    if not target.exists():
        target.write_text(text)
    if link.exists() or link.is_symlink():
        link.unlink()
    link.symlink_to(target)
    return link


def copy(source: Path, folder: Path) -> Path:
    shutil.copytree(source, folder, symlinks=True)
    return folder


def as_session(run: Path, folder: Path) -> Path:
    """The run's folder made a rig session's, by hand: ticks.csv with the session's `late_ms`
    column, and a summary.json with the `rig` block (refusals come before the rest is read)."""
    copy(run, folder)
    ticks = folder / "ticks.csv"
    with ticks.open(newline="") as f:
        rows = list(csv.reader(f))
    rows = [rows[0] + ["late_ms"]] + [row + ["0"] for row in rows[1:]]
    with ticks.open("w", newline="") as f:
        csv.writer(f).writerows(rows)
    summary = json.loads((folder / "summary.json").read_text())
    summary["rig"] = {"ended": "completed: duration reached", "outcome": "completed",
                      "timing": {"ticks": len(rows) - 1}, "faults": [], "shutdown": []}
    (folder / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    return folder


@pytest.fixture(scope="module")
def run(tmp_path_factory) -> Path:
    """A short `hapc simulate high_low_error` results folder (no animation)."""
    out = tmp_path_factory.mktemp("links") / "run"
    assert main(["simulate", "high_low_error", "--duration", "1", "--no-animation", "--quiet",
                 "--out", str(out)]) == 0
    return out


SPEC = """name: tiny
scenario: high_low_error
duration_s: 1
grid:
  controller.phi_e: [0.9, 0.98]
"""


def earlier_sweep(run: Path, tmp: Path) -> tuple[Path, Path]:
    """A spec and an earlier run's folder of it, whole (each case's summary is the run's): a
    resume has nothing to run, only the tables and figures to write."""
    from hapc_drake.sweeping.spec import load_sweep, resolved_spec_yaml

    spec = tmp / "tiny.yaml"
    spec.write_text(SPEC)
    sweep = load_sweep(str(spec))
    out = tmp / "out"
    (out / "cases").mkdir(parents=True)
    (out / "sweep.yaml").write_text(resolved_spec_yaml(sweep), encoding="utf-8")
    for case in sweep.cases:
        (out / "cases" / case.id).mkdir()
        shutil.copy(run / "summary.json", out / "cases" / case.id / "summary.json")
    return spec, out


@dataclass
class Case:
    """One command of the battery: its arguments and folder, the folders that must not change
    (snapshotted before and after), and the words its one error line must hold — or, for a
    command that must succeed (`code` 0), a check of what it wrote."""

    args: list[str]
    cwd: Path
    watch: list[Path] = field(default_factory=list)
    named: list = field(default_factory=list)
    code: int = 2
    check: Callable[[subprocess.CompletedProcess], None] | None = None


@dataclass
class World:
    """What the cases are made from: the run's folder, an earlier sweep, a scratch folder."""

    run: Path
    spec: Path
    sweep: Path
    tmp: Path


BATTERY: dict[str, Callable[[World], Case]] = {}
IN_PROCESS = {  # variants of a case a subprocess runs: through `main` here
    "out_parent_force", "out_path_too_long", "report_figure_linked_out",
    "report_damaged_summary_outcome", "report_damaged_summary_no_rig",
    "report_damaged_summary_not_an_object", "resume_keep_results_results_linked_out",
    "resume_damaged_summary_not_a_case", "resume_damaged_summary_not_utf8",
    "resume_damaged_manifest_truncated", "resume_damaged_no_manifest",
    "resume_of_a_whole_folder_writes_its_tables"}


def case(builder: Callable[[World], Case]) -> Callable[[World], Case]:
    """Register a battery case under its function's name (without `case_`)."""
    BATTERY[builder.__name__.removeprefix("case_")] = builder
    return builder


# ---- hapc plot (in place: a figure, or a folder on its way, linked out is refused) ----------

@case
def case_plot_figure_linked_out(w: World) -> Case:
    folder = copy(w.run, w.tmp / "run")
    target = w.tmp / "elsewhere" / "joints.png"
    link = link_out(folder / "joints.png", target)
    return Case(["plot", str(folder)], w.tmp, [folder, target.parent],
                [link, "leads out of", target, "--out"])


@case
def case_plot_sub_folder_linked_out(w: World) -> Case:
    """A sweep whose cases/ is a link to another disk: its kept case is not redrawn there."""
    folder = w.tmp / "sweep"
    folder.mkdir()
    (folder / "sweep.yaml").write_text("name: tiny\n")
    elsewhere = w.tmp / "elsewhere" / "cases"
    copy(w.run, elsewhere / "c0001" / "results")
    (folder / "cases").symlink_to(elsewhere, target_is_directory=True)
    return Case(["plot", str(folder)], w.tmp, [folder, elsewhere],
                [folder / "cases", "leads out of"])


@case
def case_plot_all_nan_ticks_csv(w: World) -> Case:
    folder = copy(w.run, w.tmp / "run")
    ticks = folder / "ticks.csv"
    with ticks.open(newline="") as f:
        rows = list(csv.reader(f))
    rows[1:] = [[c if c in ("stance", "swing") else "nan" for c in row] for row in rows[1:]]
    with ticks.open("w", newline="") as f:
        csv.writer(f).writerows(rows)
    return Case(["plot", str(folder)], w.tmp, [folder], [ticks, "time", "no finite number"])


# ---- --out (shared by every command): the working folder, over-long names -------------------

def working_folder(w: World) -> Path:
    here = w.tmp / "work" / "here"
    here.mkdir(parents=True)
    (here / "notes.txt").write_text("mine\n")
    return here


@case
def case_out_dot_force(w: World) -> Case:
    """--out . with --force would move the working folder aside from under the command."""
    here = working_folder(w)
    return Case(["plot", str(w.run), "--out", ".", "--force"], here, [w.tmp / "work"],
                ["--out .", "the current folder"])


@case
def case_out_parent_force(w: World) -> Case:
    here = working_folder(w)
    return Case(["simulate", "high_low_error", "--out", str(w.tmp / "work"), "--force"], here,
                [w.tmp / "work"], [w.tmp / "work", "a folder holding the current one"])


@case
def case_out_name_too_long(w: World) -> Case:
    return Case(["plot", str(w.run), "--out", str(w.tmp / "new" / ("x" * 400))], w.tmp,
                [w.tmp], ["400 bytes long", "at most 255", "… (400 characters)"])


@case
def case_out_path_too_long(w: World) -> Case:
    deep = w.tmp / "new" / "/".join(["y" * 200] * 21)
    return Case(["simulate", "high_low_error", "--out", str(deep)], w.tmp, [w.tmp],
                ["bytes long; at most"])


# ---- hapc report (a rig session only; a damaged summary.json; nothing written through) ----

@case
def case_report_of_a_simulation_folder(w: World) -> Case:
    folder = copy(w.run, w.tmp / "run")
    return Case(["report", str(folder)], w.tmp, [folder],
                [folder, "not a rig session folder", "hapc plot"])


@case
def case_report_summary_linked_out(w: World) -> Case:
    folder = as_session(w.run, w.tmp / "session")
    target = w.tmp / "elsewhere" / "summary.json"
    link = link_out(folder / "summary.json", target, json.dumps({"rig": {}}))
    return Case(["report", str(folder)], w.tmp, [folder, target.parent],
                [link, "leads out of", target])


@case
def case_report_figure_linked_out(w: World) -> Case:
    folder = as_session(w.run, w.tmp / "session")
    target = w.tmp / "elsewhere" / "fig.png"
    link = link_out(folder / "rig_session.png", target)
    return Case(["report", str(folder)], w.tmp, [folder, target.parent],
                [link, "leads out of", target])


DAMAGED_SUMMARIES = {
    "garbled": ('{"rig": {"ended": "completed", ', ["not JSON", "line 1"]),
    "timing": ('{"rig": {"timing": 3}}', ["field 'rig.timing'", "must be an object, not 3"]),
    "outcome": ('{"rig": {"outcome": "exploded"}}', ["field 'rig.outcome'", "'exploded'"]),
    "no_rig": ('{"whole_run": null}', ["field 'rig'", "missing"]),
    "not_an_object": ("[1, 2]", ["must be a JSON object"]),
}


def damaged_summary(kind: str) -> Callable[[World], Case]:
    def build(w: World) -> Case:
        folder = as_session(w.run, w.tmp / "session")
        text, words = DAMAGED_SUMMARIES[kind]
        (folder / "summary.json").write_text(text)
        return Case(["report", str(folder)], w.tmp, [folder], [folder / "summary.json", *words])
    return build


for _kind in DAMAGED_SUMMARIES:
    BATTERY[f"report_damaged_summary_{_kind}"] = damaged_summary(_kind)


# ---- hapc replay: a link out is refused at the start (serving: below) ---------------------

@case
def case_replay_animation_linked_out(w: World) -> Case:
    folder = w.tmp / "run"
    folder.mkdir()
    target = w.tmp / "elsewhere" / "secret.html"
    link = link_out(folder / "animation.html", target, "<p>secret</p>")
    return Case(["replay", str(folder), "--port", "0"], w.tmp, [folder, target.parent],
                [link, "leads out of"])


# ---- hapc sweep --resume [--keep-results] (damaged folders; links out) ---------------------

def resumed(w: World, *extra: str) -> tuple[Path, list[str]]:
    out = copy(w.sweep, w.tmp / "out")
    return out, ["sweep", str(w.spec), "--out", str(out), "--resume", *extra]


@case
def case_resume_of_a_whole_folder_writes_its_tables(w: World) -> Case:
    out, args = resumed(w, "--quiet")

    def check(done: subprocess.CompletedProcess) -> None:
        assert "all 2 cases already have a summary" in done.stdout, done.stdout
        assert (out / "cases.csv").is_file() and not (out / "INCOMPLETE").exists()
    return Case(args, w.tmp, code=0, check=check)


@case
def case_resume_cases_csv_linked_out(w: World) -> Case:
    out, args = resumed(w)
    target = w.tmp / "elsewhere" / "table.csv"
    link = link_out(out / "cases.csv", target)
    return Case(args, w.tmp, [out, target.parent], [link, "leads out of", target])


@case
def case_resume_keep_results_case_folder_linked_out(w: World) -> Case:
    """A case still to run whose folder is a link out: nothing is written there (and no
    cluster is started)."""
    out, args = resumed(w, "--keep-results")
    elsewhere = w.tmp / "elsewhere" / "c0002"
    shutil.move(out / "cases" / "c0002", elsewhere)
    (elsewhere / "summary.json").unlink()
    (elsewhere / "notes.txt").write_text("mine\n")
    (out / "cases" / "c0002").symlink_to(elsewhere, target_is_directory=True)
    return Case(args, w.tmp, [out, elsewhere], [out / "cases" / "c0002", "leads out of"])


@case
def case_resume_keep_results_results_linked_out(w: World) -> Case:
    out, args = resumed(w, "--keep-results")
    (out / "cases" / "c0001" / "summary.json").unlink()
    elsewhere = w.tmp / "elsewhere" / "results"
    elsewhere.mkdir(parents=True)
    (elsewhere / "notes.txt").write_text("mine\n")
    link = out / "cases" / "c0001" / "results"
    link.symlink_to(elsewhere, target_is_directory=True)
    return Case(args, w.tmp, [out, elsewhere], [link, "leads out of"])


DAMAGED_RESUMES = {  # what is damaged: (file, how, words)
    "garbled_summary": ("cases/c0002/summary.json", lambda p: p.write_text('{"whole_run": {'),
                        ["not JSON", "delete it to run the case again"]),
    "summary_not_a_case": ("cases/c0002/summary.json",
                           lambda p: p.write_text('{"whole_run": 3, "behaviours": []}'),
                           ["not a case summary"]),
    "summary_not_utf8": ("cases/c0001/summary.json", lambda p: p.write_bytes(b"\xff\xfe{"),
                         ["not UTF-8"]),
    "no_manifest": ("sweep.yaml", lambda p: p.unlink(), ["missing"]),
    "manifest_not_utf8": ("sweep.yaml", lambda p: p.write_bytes(b"\xff\xfe\x00name: tiny\n"),
                          ["not UTF-8"]),
    "manifest_truncated": ("sweep.yaml", lambda p: p.write_bytes(p.read_bytes()[:40]),
                           ["another sweep", "damaged"]),
}


def damaged_resume(kind: str) -> Callable[[World], Case]:
    def build(w: World) -> Case:
        out, args = resumed(w)
        file, damage, words = DAMAGED_RESUMES[kind]
        damage(out / file)
        return Case(args, w.tmp, [out], [out / file, *words])
    return build


for _kind in DAMAGED_RESUMES:
    BATTERY[f"resume_damaged_{_kind}"] = damaged_resume(_kind)


# ---- hapc identify (a recording's name quoted into the subject file's header) --------------

@case
def case_identify_recording_name_with_a_newline(w: World) -> Case:
    from hapc_drake.config.data_files import models_dir
    from hapc_drake.config.subject import load_subject
    from hapc_drake.identification.protocol import make_schedule
    from hapc_drake.identification.recording import write_recording
    from hapc_drake.identification.synthetic import QUICK_SPEC, synthetic_recording

    pilot = load_subject(models_dir() / "subjects" / "pilot.yaml").muscles["hamstrings_r"]
    name = "rec\nmuscles: {}\n\x1b[2J.csv"  # a newline that would make YAML of the rest
    recording = w.tmp / name
    write_recording(synthetic_recording(pilot, schedule=make_schedule(QUICK_SPEC), seed=3,
                                        offset_n=20.0), recording)
    subject = w.tmp / "my.yaml"

    def check(done: subprocess.CompletedProcess) -> None:
        text = subject.read_text(encoding="utf-8")
        assert quoted_name(name) in text and "\x1b" not in text
        assert all(line.startswith("#") for line in text.splitlines()[:3])
        assert load_subject(subject).muscles["hamstrings_r"].joint == "knee"  # it loads
    return Case(["identify", str(recording), "--muscle", "hamstrings_r", "--subject",
                 str(subject), "--starts", "2"], w.tmp, code=0, check=check)


@pytest.fixture(scope="module")
def battery(run, tmp_path_factory) -> dict[str, tuple]:
    """Every case set up and snapshotted; the subprocess ones run (AT_ONCE side by side) and
    snapshotted again (the others run in their test)."""
    spec, sweep = earlier_sweep(run, tmp_path_factory.mktemp("sweep"))
    cases = {name: build(World(run, spec, sweep, tmp_path_factory.mktemp(name)))
             for name, build in BATTERY.items()}
    before = {name: snapshot(*c.watch) for name, c in cases.items()}
    spawned = [name for name in cases if name not in IN_PROCESS]
    with ThreadPoolExecutor(AT_ONCE) as pool:
        done = dict(zip(spawned, pool.map(lambda n: hapc(*cases[n].args, cwd=cases[n].cwd),
                                          spawned), strict=True))
    return {name: (c, done.get(name), before[name], snapshot(*c.watch))
            for name, c in cases.items()}


@pytest.mark.parametrize("name", list(BATTERY))
def test_battery(battery, name, capsys, monkeypatch):
    c, done, before, after = battery[name]
    if done is None:  # a variant: the same command through `main`, here
        monkeypatch.chdir(c.cwd)
        capsys.readouterr()
        code = main(c.args)
        said = capsys.readouterr()
        done = subprocess.CompletedProcess(c.args, code, said.out, said.err)
        after = snapshot(*c.watch)
    if c.code == 0:
        assert done.returncode == 0 and "Traceback" not in done.stderr, done.stderr
    else:
        refused(done, *c.named)
    if c.check is not None:
        c.check(done)
    assert after == before  # the link's target and the folder's other files: unchanged


# ---- hapc replay, serving: a regular file inside DIR only, to its own Host only ------------

def get(port: int, path: str, host: str) -> tuple[int, bytes]:
    connection = http.client.HTTPConnection("127.0.0.1", port, timeout=10)
    try:
        connection.request("GET", path, headers={"Host": host})
        response = connection.getresponse()
        return response.status, response.read()
    finally:
        connection.close()


def test_replay_serves_only_its_file_and_only_to_its_own_host(tmp_path):
    folder = tmp_path / "run"
    folder.mkdir()
    page = b"<html><body>the run</body></html>"
    (folder / "animation.html").write_bytes(page)
    (folder / "ticks.csv").write_text("time\n0\n")
    secret = tmp_path / "elsewhere" / "secret.html"
    secret.parent.mkdir()
    secret.write_text("<p>secret</p>")
    process = subprocess.Popen([sys.executable, "-m", "hapc_drake.cli", "replay", str(folder),
                                "--port", "0"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               text=True, env=ENV)
    try:
        line = process.stdout.readline()
        found = re.search(r"http://127\.0\.0\.1:(\d+)/animation\.html", line)
        assert found, (line, process.stderr.read() if process.poll() is not None else "")
        port = int(found.group(1))
        assert get(port, "/animation.html", f"127.0.0.1:{port}") == (200, page)
        assert get(port, "/", f"localhost:{port}") == (200, page)
        for host in (f"evil.example:{port}", "127.0.0.1:1", f"127.0.0.1.evil.example:{port}",
                     ""):  # DNS rebinding: another name for 127.0.0.1, or none at all
            assert get(port, "/animation.html", host)[0] == 421, host
        for path in ("/../ticks.csv", "/ticks.csv", "/animation.html/../ticks.csv",
                     "/%2e%2e/elsewhere/secret.html"):
            status, body = get(port, path, f"127.0.0.1:{port}")
            assert status == 404 and b"time" not in body, path
        link_out(folder / "animation.html", secret)  # swapped while served: not followed out
        status, body = get(port, "/animation.html", f"127.0.0.1:{port}")
        assert status == 403 and b"secret" not in body
        (folder / "animation.html").unlink()
        os.mkfifo(folder / "animation.html")  # not a regular file: not read (nor waited on)
        assert get(port, "/animation.html", f"127.0.0.1:{port}")[0] == 403
    finally:
        process.send_signal(signal.SIGINT)
        stdout, stderr = process.communicate(timeout=10)
    assert process.returncode == 0 and "stopped serving" in stdout, stderr


# ---- the shared helpers, in-process ----------------------------------------------------------

def test_confined_path_allows_links_inside_and_names_the_one_out(tmp_path):
    folder = tmp_path / "dir"
    (folder / "inside").mkdir(parents=True)
    (folder / "in").symlink_to("inside")
    (folder / "out").symlink_to(tmp_path)
    (folder / "loop").symlink_to("loop")
    assert confined_path(folder, "a.png", "x") == folder / "a.png"
    assert confined_path(folder, "in/a.png", "x") == folder / "in" / "a.png"  # stays inside
    with pytest.raises(UsageError, match=r"dir/out is a symbolic link that leads out of"):
        confined_path(folder, "out/deeper/a.png", "x")
    with pytest.raises(UsageError, match="leads out of"):
        confined_path(folder, "in/../../a.png", "x")
    with pytest.raises(UsageError, match="link loop"):
        confined_path(folder, "loop", "x")


def test_the_default_folder_of_a_long_scenario_name_is_cut_to_fit(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    out = prepare_out(None, "n" * 400, False)
    assert out.is_dir() and len(out.name.encode()) <= 255 and out.parent == Path("results")
    assert quoted_name("plain µ name.csv") == "plain µ name.csv"
    assert quoted_name("a\nb") == "'a\\nb'"
