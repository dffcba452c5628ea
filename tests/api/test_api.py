"""The Python API (`hapc_drake.run`, `compare`, `sweep`): what it returns equals what the
commands write, a bad input raises ConfigError with the command line's message, and the
README's Python example runs as written."""

import dataclasses as dc
import json
import os
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import pandas as pd
import pytest

import hapc_drake
from hapc_drake.config.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[2]
HAPC = [sys.executable, "-m", "hapc_drake.cli"]
SHORT_S = 3.0
WALL_KEYS = ("wall_time_s",)  # a run's speed: not a result


def _hapc(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    """`hapc ARGS` in `cwd`, from the package this test imports (the checkout's, also where
    an installed copy sits beside it), so both sides name the same files."""
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        p for p in (str(ROOT), os.environ.get("PYTHONPATH", "")) if p)}
    return subprocess.run([*HAPC, *args], cwd=cwd, capture_output=True, text=True,
                          timeout=600, env=env)


def _without_wall(summary: dict) -> dict:
    """A summary without the wall-clock figures (two runs of one scenario differ only there)."""
    return {k: _without_wall(v) if isinstance(v, dict) else v for k, v in summary.items()
            if k not in WALL_KEYS}


@pytest.fixture(scope="module")
def short_run():
    """high_low_error for SHORT_S with one override, from the API."""
    return hapc_drake.run("high_low_error", duration_s=SHORT_S,
                          overrides={"controller.phi_e": 0.3})


def test_run_writes_the_folder_hapc_simulate_writes(short_run, tmp_path):
    ours = short_run.write(tmp_path / "api", animation=False)
    cli = _hapc("simulate", "high_low_error", "--duration", str(SHORT_S), "--set",
                "controller.phi_e=0.3", "--no-animation", "--out", str(tmp_path / "cli"),
                "--quiet", cwd=tmp_path)
    assert cli.returncode == 0, cli.stderr
    theirs = tmp_path / "cli"
    assert sorted(p.name for p in ours.iterdir()) == sorted(p.name for p in theirs.iterdir())
    for name in ("ticks.csv", "cycles.csv", "motion.mot", "controls.sto", "subject.yaml"):
        assert (ours / name).read_bytes() == (theirs / name).read_bytes(), name
    scenario = [(f / "scenario.yaml").read_text().split("\n", 1)[1] for f in (ours, theirs)]
    assert scenario[0] == scenario[1]  # (the first line says where each was written)
    written = json.loads((ours / "summary.json").read_text())
    assert _without_wall(written) == _without_wall(json.loads((theirs / "summary.json")
                                                              .read_text()))
    assert _without_wall(short_run.summary) == _without_wall(written)
    assert not (ours / "INCOMPLETE").exists()


def test_tables_are_the_csv_files(short_run, tmp_path):
    folder = short_run.write(tmp_path / "run", animation=False)
    ticks = pd.read_csv(folder / "ticks.csv")
    assert list(short_run.ticks.columns) == list(ticks.columns)
    assert len(short_run.ticks) == len(ticks) == round(SHORT_S * 100)
    numeric = ticks.select_dtypes("number").columns
    pd.testing.assert_frame_equal(short_run.ticks[numeric], ticks[numeric], rtol=1e-5,
                                  check_dtype=False)
    cycles = pd.read_csv(folder / "cycles.csv")
    assert list(short_run.cycles.columns) == list(cycles.columns)
    assert len(short_run.cycles) == len(cycles) > 0
    # the override took: the scenario the run used, and what it wrote
    assert short_run.loaded.scenario.controller.phi_e == 0.3
    assert "phi_e: 0.3" in (folder / "scenario.yaml").read_text()


BAD_OVERRIDES = [
    {"controller.phi_x": 1.0},  # no such field
    {"controller.phi_e": 3.0},  # out of its range
    {"human.behaviours[0].cycles": 2.5},  # a whole-number field
    {"human.behaviours[9].cycles": 4},  # index out of range
    {"controller": 1.0},  # a section, not a number
    {"controller.r_db_deg": 9.0},  # refused across fields (above r_fesb0_deg)
]


@pytest.mark.parametrize("overrides", BAD_OVERRIDES, ids=lambda o: next(iter(o)))
def test_a_bad_override_raises_the_command_lines_message(overrides, tmp_path):
    with pytest.raises(hapc_drake.ConfigError) as raised:
        hapc_drake.load("high_low_error", overrides=overrides)
    ((path, value),) = overrides.items()
    cli = _hapc("simulate", "high_low_error", "--set", f"{path}={value}", "--out",
                str(tmp_path / "never"), cwd=tmp_path)
    assert cli.returncode == 2
    assert cli.stderr.strip() == f"hapc: error: {raised.value}"
    assert not (tmp_path / "never").exists()


def test_a_replaced_scenario_gets_the_files_checks():
    loaded = load_scenario("high_low_error")
    bad = dc.replace(loaded, scenario=dc.replace(
        loaded.scenario, controller=dc.replace(loaded.scenario.controller, phi_f=1.5)))
    with pytest.raises(hapc_drake.ConfigError, match=r"field 'controller.phi_f': must be in"):
        hapc_drake.run(bad, duration_s=SHORT_S)
    with pytest.raises(hapc_drake.ConfigError, match=r"'duration_s \(argument\)'.*\[0.1, 3600\]"):
        hapc_drake.run(loaded, duration_s=float("nan"))
    with pytest.raises(hapc_drake.ConfigError, match=r"controller.variant.*one of"):
        hapc_drake.load(loaded, variant="PID")


def _two_variant_scenario(folder: Path) -> Path:
    """The bundled comparison with HAPC and HPC only."""
    text = (ROOT / "scenarios" / "controller_comparison.yaml").read_text()
    text = re.sub(r"(?m)^variants:.*$", "variants: [HAPC, HPC]", text)
    assert "variants: [HAPC, HPC]" in text
    file = folder / "two.yaml"
    file.write_text(text)
    return file


def test_compare_returns_and_writes_what_hapc_compare_does(tmp_path):
    scenario = _two_variant_scenario(tmp_path)
    result = hapc_drake.compare(scenario, overrides={"duration_s": SHORT_S})
    assert list(result.table["variant"]) == ["HAPC", "HPC"]
    hapc_row = result.table.set_index("variant").loc["HAPC"]
    ratios = [c for c in result.table.columns if c.endswith("_norm") and "sum" not in c]
    assert ratios and all(hapc_row[c] == 1.0 or pd.isna(hapc_row[c]) for c in ratios)
    assert result.changes is not None and len(result.changes) > 0
    ours = result.write(tmp_path / "api", animation=False)
    cli = _hapc("compare", str(scenario), "--set", f"duration_s={SHORT_S}", "--no-animation",
                "--out", str(tmp_path / "cli"), "--quiet", cwd=tmp_path)
    assert cli.returncode == 0, cli.stderr
    theirs = tmp_path / "cli"
    assert sorted(p.name for p in ours.iterdir()) == sorted(p.name for p in theirs.iterdir())
    for name in ("comparison.csv", "comparison.md", "HAPC/ticks.csv", "HPC/ticks.csv"):
        assert (ours / name).read_bytes() == (theirs / name).read_bytes(), name


def test_sweep_returns_and_writes_what_hapc_sweep_does(tmp_path):
    spec = tmp_path / "tiny.yaml"
    spec.write_text(textwrap.dedent(f"""\
        name: tiny
        scenario: high_low_error
        duration_s: {SHORT_S}
        grid:
          controller.phi_e: [0.2, 0.4]
        """))
    result = hapc_drake.sweep(spec, workers=1)
    assert list(result.cases["case"]) == ["c0001", "c0002"]
    assert list(result.cases["controller.phi_e"]) == [0.2, 0.4]
    assert set(result.cases["status"]) == {"ok"}
    ours = result.write(tmp_path / "api")
    cli = _hapc("sweep", str(spec), "--workers", "1", "--out", str(tmp_path / "cli"),
                "--quiet", cwd=tmp_path)
    assert cli.returncode == 0, cli.stderr
    theirs = tmp_path / "cli"
    for name in ("cases.csv", "sweep.yaml"):
        assert (ours / name).read_bytes() == (theirs / name).read_bytes(), name
    case = "cases/c0002/scenario.yaml"  # its first line says where it was written
    assert ((ours / case).read_text().split("\n", 1)[1]
            == (theirs / case).read_text().split("\n", 1)[1])
    assert _without_wall(json.loads((ours / "cases/c0002/summary.json").read_text())) == \
        _without_wall(json.loads((theirs / "cases/c0002/summary.json").read_text()))
    from_file = pd.read_csv(ours / "cases.csv")
    metric = "rms_tracking_error_deg"
    assert list(from_file[metric]) == pytest.approx(list(result.cases[metric]), rel=1e-5)


def _readme_python_example() -> str:
    """The README's Python block under "From Python, for studies"."""
    text = (ROOT / "README.md").read_text()
    found = re.search(r"From Python, for studies.*?```python\n(.*?)```", text, re.S)
    assert found, "README.md: no ```python block after 'From Python, for studies'"
    return found[1]


def test_the_readme_python_example_runs_as_written(tmp_path, monkeypatch):
    code = _readme_python_example()
    assert "hapc_drake.run(" in code and ".write(" in code
    monkeypatch.chdir(tmp_path)
    exec(compile(code, "README.md", "exec"), {})
    folders = [p for p in (tmp_path / "results").iterdir() if p.is_dir()]
    assert folders, "the example writes no results folder"
    for folder in folders:  # a run's folder, or a comparison's (a run's per variant)
        runs = [folder] if (folder / "summary.json").is_file() else [
            p for p in folder.iterdir() if p.is_dir()]
        assert runs and all((r / "summary.json").is_file() for r in runs), folder
        assert not (folder / "INCOMPLETE").exists()


def test_the_ticks_hold_the_patients_intention(short_run):
    """q_intended_<joint> (deg) is the trajectory the patient's reflex PD tracks: the angle they
    reach is within a few degrees of it (the low-error start), and it is not the angle itself."""
    ticks = short_run.ticks
    for joint in ("right_hip", "right_knee", "left_hip", "left_knee"):
        gap = ticks[f"q_intended_{joint}"] - ticks[f"q_{joint}"]
        rms = float((gap ** 2).mean() ** 0.5)
        assert 0.05 < rms < 6.0, (joint, rms)
    fig = short_run.figure("joints.png")
    labels = {line.get_label() for ax in fig.axes for line in ax.get_lines()}
    assert any("intended" in label for label in labels)
    with pytest.raises(ValueError, match="its figures: fig3_adaptation.png, path.png"):
        short_run.figure("fitness.png")
