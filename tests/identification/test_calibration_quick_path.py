"""The README's calibration quick path ("A complete run from a fresh install, ..."), run as
written in an empty folder: protocol, synthetic recording, fit into a new subject file, and
`hapc simulate high_low_error` with that subject on all eight channels."""

import json
import shlex
import subprocess
import sys
from pathlib import Path

from hapc_drake.config.scenario import load_scenario
from hapc_drake.config.subject import load_subject

README = Path(__file__).resolve().parents[2] / "README.md"
INTRO = "A complete run from a fresh install, with a simulated recording in place of the rig:"


def quick_path() -> list[list[str]]:
    """The commands of the fenced block after INTRO, one argument list per line."""
    text = README.read_text(encoding="utf-8")
    start = text.index("```\n", text.index(INTRO)) + len("```\n")
    block = text[start:text.index("```", start)]
    return [shlex.split(line, comments=True) for line in block.splitlines() if line.strip()]


def hapc() -> list[str]:
    """The `hapc` of this environment (the venv's script, else the module)."""
    script = Path(sys.executable).with_name("hapc")
    return [str(script)] if script.is_file() else [sys.executable, "-m", "hapc_drake.cli"]


def test_the_readme_calibration_quick_path_runs_as_written(tmp_path):
    commands = quick_path()
    assert [c[:2] for c in commands] == [["hapc", "protocol"], ["hapc", "identify"],
                                         ["hapc", "identify"], ["hapc", "simulate"]]
    said = []
    for argv in commands:
        done = subprocess.run(hapc() + argv[1:], cwd=tmp_path, capture_output=True, text=True,
                              timeout=300)
        assert done.returncode == 0, (argv, done.stdout, done.stderr)
        said.append(done.stdout)
    assert "flagged, relative SE over the 30 % limit: offset_n" in said[2]
    assert "wrote muscles.quadriceps_r into my.yaml (new file)" in said[2]
    subject = load_subject(tmp_path / "my.yaml")
    assert set(load_scenario("high_low_error").scenario.channels) <= set(subject.muscles)
    assert "hapc identify wrote muscles.quadriceps_r" in (tmp_path / "my.yaml").read_text()
    report = json.loads((tmp_path / "rec.fit.json").read_text())
    assert {"offset_n", "t_e_s"} <= set(report["flagged"])  # both 0 in the recording
    assert (tmp_path / "rec.fit.png").is_file() and not (tmp_path / "my.yaml.bak").exists()
    (run,) = (tmp_path / "results").iterdir()
    assert load_subject(run / "subject.yaml") == subject
    assert json.loads((run / "summary.json").read_text())["whole_run"]["duration_s"] > 60
