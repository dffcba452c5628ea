"""The `hapc` command, run in-process: listing, simulating into a results folder that is never
overwritten and can be rerun on its own, and refusing bad input before anything runs."""

import csv
import json
import shutil
from pathlib import Path

import pytest

from hapc_drake.cli.common import prepare_out
from hapc_drake.cli.main import main
from hapc_drake.config.data_files import scenarios_dir
from hapc_drake.config.scenario import load_scenario

BUNDLED_SCENARIO = scenarios_dir() / "high_low_error.yaml"
SHORT = ["--duration", "0.3", "--quiet"]
TABLES = ["ticks.csv", "cycles.csv", "summary.json", "scenario.yaml", "subject.yaml",
          "motion.mot", "controls.sto"]
FIGURES = ["fig3_adaptation.png", "path.png", "joints.png"]
ANIMATION = ["animation.html"]  # the run in the browser (tests/animation/)
TICKS_HEADER_START = "time,q_right_hip,q_ref_right_hip,err_right_hip,exo_torque_right_hip"
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def snapshot(folder: Path) -> dict[str, bytes]:
    """Every file below `folder` by relative path, with its bytes."""
    return {str(p.relative_to(folder)): p.read_bytes()
            for p in sorted(folder.rglob("*")) if p.is_file()}


def listed_files(stdout: str) -> list[str]:
    """The file names the command prints, indented, after its `results:` line."""
    lines = stdout.splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith("results: "))
    return [line.strip() for line in lines[start + 1:] if line.startswith("  ")]


def ticks_header(folder: Path) -> list[str]:
    with (folder / "ticks.csv").open() as f:
        return next(csv.reader(f))


def make_old_results(out: Path) -> dict[str, bytes]:
    (out / "figs").mkdir(parents=True)
    (out / "ticks.csv").write_text("time\n0.01\n")
    (out / "notes.txt").write_text("precious run, do not lose\n")
    (out / "figs" / "a.png").write_bytes(PNG_MAGIC + b"old")
    return snapshot(out)


# --- commands that do not simulate ------------------------------------------------------------


def test_scenarios_lists_the_bundled_ones(capsys):
    assert main(["scenarios"]) == 0
    out = capsys.readouterr().out
    rows = [line.split() for line in out.splitlines()]
    names = [row[0] for row in rows]
    assert "high_low_error" in names
    assert names == sorted(p.stem for p in scenarios_dir().glob("*.yaml"))
    path = Path(rows[names.index("high_low_error")][1])
    assert path == BUNDLED_SCENARIO and path.is_file()


def test_existing_non_empty_out_is_refused_and_untouched(tmp_path, capsys):
    out = tmp_path / "results"
    before = make_old_results(out)
    assert main(["simulate", "high_low_error", "--out", str(out), *SHORT]) == 2
    captured = capsys.readouterr()
    assert captured.err.startswith("hapc: error: ")
    assert f"--out {out}: folder exists and is not empty" in captured.err
    assert "--force" in captured.err
    assert captured.out == ""  # refused before anything ran or was printed
    assert snapshot(out) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["results"]  # nothing moved aside


def test_out_that_is_a_file_is_refused(tmp_path, capsys):
    out = tmp_path / "results"
    out.write_text("not a folder\n")
    assert main(["simulate", "high_low_error", "--out", str(out), *SHORT]) == 2
    assert f"hapc: error: --out {out}: exists and is not a folder" in capsys.readouterr().err
    assert out.read_text() == "not a folder\n"


def test_prepare_out_with_force_renames_the_old_folder_aside(tmp_path, capsys):
    out = tmp_path / "results"
    before = make_old_results(out)
    assert prepare_out(out, "high_low_error", force=True) == out
    assert out.is_dir() and not any(out.iterdir())
    (aside,) = [p for p in tmp_path.iterdir() if p != out]
    assert aside.name.startswith("results.old-")
    assert snapshot(aside) == before
    assert f"moved the existing {out} to {aside}" in capsys.readouterr().out


def test_prepare_out_with_force_twice_in_a_row_keeps_both_old_folders(tmp_path):
    """Regression: the aside name had 1 s resolution, so a second --force within the same
    second failed with an uncaught OSError (Directory not empty)."""
    out = tmp_path / "results"
    for i in range(3):
        out.mkdir(exist_ok=True)
        (out / "run.txt").write_text(f"run {i}\n")
        prepare_out(out, "high_low_error", force=True)
    asides = sorted(p for p in tmp_path.iterdir() if p != out)
    assert len(asides) == 3
    assert sorted((p / "run.txt").read_text() for p in asides) == ["run 0\n", "run 1\n",
                                                                    "run 2\n"]


def test_prepare_out_accepts_a_new_or_empty_folder(tmp_path):
    new = tmp_path / "a" / "b"
    assert prepare_out(new, "x", force=False) == new and new.is_dir()
    assert prepare_out(new, "x", force=False) == new  # empty: fine without --force
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a"]


@pytest.mark.parametrize("give_out", [True, False])
def test_bad_scenario_file_is_refused_before_any_folder_is_made(tmp_path, monkeypatch, capsys,
                                                                  give_out):
    bad = tmp_path / "bad.yaml"
    bad.write_text(BUNDLED_SCENARIO.read_text().replace("variant: HAPC",
                                                        "variant: HAPC\n  phi_f: 1.0"))
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)  # the default --out would be results/<name>-<date> here
    out = tmp_path / "out"
    argv = ["simulate", str(bad), *SHORT] + (["--out", str(out)] if give_out else [])
    assert main(argv) == 2
    captured = capsys.readouterr()
    assert captured.err == (f"hapc: error: {bad}: field 'controller.phi_f': "
                            "must be in [0, 1) (got 1.0)\n")
    assert captured.out == ""
    assert not out.exists()
    assert list(work.iterdir()) == []


def test_unknown_scenario_name_is_refused(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["simulate", "no_such_scenario", "--out", str(out), *SHORT]) == 2
    err = capsys.readouterr().err
    assert err.startswith("hapc: error: no scenario named 'no_such_scenario'")
    assert "high_low_error" in err
    assert not out.exists()


@pytest.mark.parametrize("duration", ["-1", "0"])
def test_non_positive_duration_is_refused(tmp_path, capsys, duration):
    out = tmp_path / "out"
    assert main(["simulate", "high_low_error", "--out", str(out), "--duration", duration,
                 "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err == ("hapc: error: hapc simulate: argument --duration: must be a finite number in "
                   f"[0.1, 3600] s (got '{duration}') (see hapc simulate --help)\n")
    assert not out.exists()


# --- the results folder (written by results.write_results, which `hapc simulate` calls) -------


@pytest.fixture(scope="module")
def short_run():
    """The bundled scenario simulated for 0.3 s (shared: building the diagram takes time)."""
    from hapc_drake.sim.simulate import simulate

    loaded = load_scenario("high_low_error")
    return loaded, simulate(loaded, duration_s=0.3)


def test_results_tables_and_resolved_files(short_run, tmp_path):
    from hapc_drake.results.tables import write_results

    loaded, log = short_run
    out = tmp_path / "run"
    out.mkdir()
    summary = write_results(out, loaded, log)
    assert sorted(p.name for p in out.iterdir()) == sorted(TABLES)
    check_tables(out)
    # json cannot compare NaN (metrics of the behaviour not reached in 0.3 s): compare text
    assert json.dumps(summary) == json.dumps(json.loads((out / "summary.json").read_text()))
    assert "NaN" not in json.dumps(summary["whole_run"])
    assert "NaN" not in json.dumps(summary["behaviours"]["high_error"])
    # scenario.yaml points at the subject.yaml beside it: the folder reruns on its own
    moved = tmp_path / "moved"
    shutil.copytree(out, moved)
    again = load_scenario(str(moved / "scenario.yaml"))
    assert again.subject_file == moved / "subject.yaml"
    assert again.subject == loaded.subject
    assert again.scenario.subject == "subject.yaml"
    assert again.scenario.__dict__ == {**loaded.scenario.__dict__, "subject": "subject.yaml"}


def test_results_folder_reruns_on_its_own(short_run, tmp_path):
    from hapc_drake.results.tables import write_results
    from hapc_drake.sim.simulate import simulate

    loaded, log = short_run
    first = tmp_path / "first"
    first.mkdir()
    write_results(first, loaded, log)
    moved = tmp_path / "moved"
    shutil.move(first, moved)
    again = load_scenario(str(moved / "scenario.yaml"))
    second = tmp_path / "second"
    second.mkdir()
    write_results(second, again, simulate(again, duration_s=0.2))
    rows = (second / "ticks.csv").read_text().splitlines()
    assert rows[0] == (moved / "ticks.csv").read_text().splitlines()[0]
    assert len(rows) == 1 + 20
    # same scenario, seed and subject: the first 0.2 s are the same run
    assert rows[1:] == (moved / "ticks.csv").read_text().splitlines()[1:21]


def check_tables(out: Path, seconds: float = 0.3) -> None:
    """ticks.csv, cycles.csv, summary.json, scenario.yaml and subject.yaml of a short run."""
    header_line = (out / "ticks.csv").read_text().splitlines()[0]
    assert header_line.startswith(TICKS_HEADER_START)
    header = header_line.split(",")
    for column in ("pw_hamstrings_r", "act_hamstrings_r", "fitness_hamstrings_r", "r_fesb",
                   "phase_right", "cycle_left"):
        assert column in header, column
    i = header.index("r_fesb")
    assert header[i:i + 5] == ["r_fesb", "phase_right", "phase_left", "cycle_right",
                               "cycle_left"]
    # then the simulated subject's physics: the intention, the agents' torques, the ground,
    # the body
    assert header[i + 5:i + 10] == [*(f"q_intended_{j}" for j in ("right_hip", "right_knee",
                                                                    "left_hip", "left_knee")),
                                    "human_torque_right_hip_nm"]
    assert header[-3:] == ["pelvis_height_m", "ankle_right_deg", "ankle_left_deg"]
    with (out / "ticks.csv").open() as f:
        rows = list(csv.DictReader(f))
    ticks = round(seconds * 100)  # one row per 100 Hz controller tick, t = 0 dropped
    assert len(rows) == ticks
    assert float(rows[0]["time"]) == pytest.approx(0.01)
    assert float(rows[-1]["time"]) == pytest.approx(seconds)
    assert {r["phase_right"] for r in rows} <= {"stance", "swing"}
    assert float(rows[0]["r_fesb"]) == 6.0  # r_fesb0_deg at the start
    assert all(0.0 <= float(r["fitness_hamstrings_r"]) <= 1.0 for r in rows)
    cycles = (out / "cycles.csv").read_text().splitlines()
    assert cycles[0].startswith(
        "leg,cycle,t_start,t_end,complete_stance,complete_swing,K_hip_stance")
    assert len(cycles) == 1  # no gait cycle completes in 0.3 s
    summary = json.loads((out / "summary.json").read_text())
    assert summary["scenario"] == "high_low_error"
    assert summary["variant"] == "HAPC"
    assert list(summary["behaviours"]) == ["high_error", "low_error"]
    assert summary["cycles_completed"] == {"right": 0, "left": 0}
    assert summary["whole_run"]["duration_s"] == pytest.approx(seconds)
    scenario_text = (out / "scenario.yaml").read_text()
    assert scenario_text.startswith(f"# Resolved scenario (from {BUNDLED_SCENARIO})")
    assert "\nsubject: subject.yaml\n" in scenario_text
    assert (out / "subject.yaml").read_text().startswith("# Subject used (from ")
    assert "u_thr_us: 100.0" in (out / "subject.yaml").read_text()


# --- the figures ------------------------------------------------------------------------------


def test_fig3_of_a_run_without_a_completed_cycle(short_run, tmp_path):
    from hapc_drake.results.plots import fig3_figure, run_labels, save
    from hapc_drake.results.tables import align

    loaded, log = short_run
    save(fig3_figure(align(log, len(loaded.scenario.channels)), run_labels(loaded)),
         tmp_path / "fig3.png")
    assert (tmp_path / "fig3.png").read_bytes().startswith(PNG_MAGIC)


def test_path_and_joint_figures(short_run, tmp_path):
    from hapc_drake.results.plots import joints_figure, path_figure, run_labels, save
    from hapc_drake.results.tables import align

    loaded, log = short_run
    ticks = align(log, len(loaded.scenario.channels))
    save(path_figure(ticks, run_labels(loaded)), tmp_path / "path.png")
    save(joints_figure(ticks, run_labels(loaded)), tmp_path / "joints.png")
    for name in ("path.png", "joints.png"):
        assert (tmp_path / name).read_bytes().startswith(PNG_MAGIC), name


# --- `hapc simulate` end to end ---------------------------------------------------------------


def simulate_into(out: Path, capsys, scenario: str = "high_low_error", *extra: str) -> str:
    """Run `hapc simulate` and return its stdout; asserts success."""
    code = main(["simulate", scenario, "--out", str(out), *SHORT, *extra])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    assert captured.err == ""  # --quiet: no progress bar
    return captured.out


def test_simulate_writes_the_results_folder(tmp_path, capsys):
    out = tmp_path / "run"
    stdout = simulate_into(out, capsys)
    assert stdout.startswith(f"scenario high_low_error ({BUNDLED_SCENARIO}), subject pilot, "
                             "controller HAPC, 64 human cycles, channels: hip_flexor_r, ")
    assert "simulated 0.3 s in " in stdout
    assert f"results: {out.resolve()}" in stdout
    listed = listed_files(stdout)
    assert listed[:len(TABLES)] == TABLES
    assert sorted(listed[len(TABLES):]) == sorted(FIGURES + ANIMATION)
    for name in listed:
        assert (out / name).is_file() and (out / name).stat().st_size > 0, name
    for name in FIGURES:
        assert (out / name).read_bytes().startswith(PNG_MAGIC), name
    assert sorted(p.name for p in out.iterdir()) == sorted(TABLES + FIGURES + ANIMATION)
    check_tables(out)


def test_force_moves_the_old_folder_aside_and_writes_a_new_one(tmp_path, capsys):
    out = tmp_path / "run"
    before = make_old_results(out)
    stdout = simulate_into(out, capsys, "high_low_error", "--force")
    (aside,) = [p for p in tmp_path.iterdir() if p != out]
    assert aside.name.startswith("run.old-")
    assert snapshot(aside) == before
    assert f"moved the existing {out} to {aside}" in stdout
    assert sorted(p.name for p in out.iterdir()) == sorted(TABLES + FIGURES + ANIMATION)
    check_tables(out)


def test_simulate_reruns_from_the_results_folder(tmp_path, capsys):
    first = tmp_path / "first"
    simulate_into(first, capsys)
    moved = tmp_path / "elsewhere" / "copy"
    shutil.copytree(first, moved)  # self-contained: nothing refers back to the first folder
    second = tmp_path / "second"
    code = main(["simulate", str(moved / "scenario.yaml"), "--out", str(second),
                 "--duration", "0.2", "--quiet"])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    assert f"({moved / 'scenario.yaml'}), subject pilot" in captured.out
    assert ticks_header(second) == ticks_header(first)
    rows = (second / "ticks.csv").read_text().splitlines()
    assert len(rows) == 1 + 20
    assert rows[1:] == (first / "ticks.csv").read_text().splitlines()[1:21]
