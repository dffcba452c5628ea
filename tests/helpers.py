"""Helpers the tests share across folders (plain functions and constants, not tests and not
fixtures; fixtures live in the conftest.py of the level they serve): one periodic tick of a
system, the ILC laws checked row to row, scenarios written with a change, a headless browser,
and `hapc` run as a user runs it with the check of a refusal."""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from hapc_drake.config.data_files import SOURCE_ROOT, scenarios_dir


def tick(system, context) -> None:
    """Apply the system's (single) periodic discrete update to `context`, as one 100 Hz tick."""
    context.SetDiscreteState(system.EvalUniquePeriodicDiscreteUpdate(context))


def assert_ilc_laws_hold(rows: list[dict], channels: list[str], phi: float = 0.95,
                         K0: float = 340.0) -> int:
    """The K and γ of each cycles.csv row after a leg's first are what the ILC laws give from
    the row before for the phases that were complete, and unchanged for those that were not
    (a partial cycle teaches nothing); returns the number of rows checked."""
    groups = {c.rsplit("_", 1)[0] for c in channels}
    checked = 0
    for leg in ("right", "left"):
        mine = [r for r in rows if r["leg"] == leg]
        for now, after in zip(mine[:-1], mine[1:], strict=True):
            for phase in ("stance", "swing"):
                learned = now[f"complete_{phase}"] == "1"
                for joint in ("hip", "knee"):
                    K = float(now[f"K_{joint}_{phase}"])
                    rms = float(now[f"rms_exo_{joint}_{phase}"])
                    expected = phi * K + (1 - phi) * K0 * rms if learned else K
                    assert float(after[f"K_{joint}_{phase}"]) == pytest.approx(expected,
                                                                               rel=1e-5)
                for group in groups:
                    joint = "hip" if group.startswith("hip") else "knee"
                    gamma = float(now[f"gamma_{group}_{phase}"])
                    rms = float(now[f"rms_fes_{joint}_{phase}"])
                    expected = min(1.0, max(0.0, phi * gamma + (1 - phi) * rms)) if learned \
                        else gamma
                    assert float(after[f"gamma_{group}_{phase}"]) == pytest.approx(
                        expected, rel=1e-5, abs=1e-9)
            checked += 1
    return checked


# Scenarios written with a change ----------------------------------------------------------

def high_low_error_with(path, *blocks: str):
    """Write the bundled high_low_error scenario to `path` with its `plant` block replaced by
    `blocks` (YAML lines such as "plant: {time_step_s: 0.01}"); returns the path."""
    text = (scenarios_dir() / "high_low_error.yaml").read_text()
    lines = [ln for ln in text.splitlines() if not ln.startswith(
        ("plant:", "  time_step", "  integrator", "  max_step"))]
    path.write_text("\n".join([*lines, *blocks]) + "\n")
    return path


def tolerant_rig_scenario(folder):
    """rig_emulated (written into `folder`) with an exo link budget of 0.5 s and no limit on late
    ticks: a stall of this shared machine must not end a session whose subject is something
    else."""
    text = (scenarios_dir() / "rig_emulated.yaml").read_text()
    file = folder / "rig_tolerant.yaml"
    file.write_text(text.replace("late_ticks_allowed: 100 ", "late_ticks_allowed: 100000 ")
                    .replace("stale_after_s: 0.030", "stale_after_s: 0.500"))
    return file


def short_scenario(tmp_path, cycles: int = 3, variants: str = "[HAPC, HPC, EPC, FPC]"):
    """controller_comparison (written into `tmp_path`) shortened to `cycles` cycles of
    `variants`."""
    text = (scenarios_dir() / "controller_comparison.yaml").read_text()
    text = text.replace("cycles: 32", f"cycles: {cycles}").replace(
        "variants: [HAPC, HPC, EPC, FPC]", f"variants: {variants}")
    path = tmp_path / "short.yaml"
    path.write_text(text)
    return path


# A headless browser for the tests that look at a page (the animation, the rig's live view) ---

CHROMIUM = next((p for p in map(shutil.which, ("chromium", "chromium-browser",
                                               "google-chrome")) if p), None)
needs_chromium = pytest.mark.skipif(
    CHROMIUM is None, reason="no Chromium found (Debian: apt-get install chromium); the "
    "page is not rendered")


# `hapc` as a user runs it (a subprocess), and what a refusal looks like --------------------

# high_low_error, with the variants `hapc compare` needs
SCENARIO = ((SOURCE_ROOT / "scenarios" / "high_low_error.yaml").read_text()
            + "variants: [HAPC, HPC]\n")


def hapc(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1"}
    return subprocess.run([sys.executable, "-m", "hapc_drake.cli", *args], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=120)


def assert_refused(result: subprocess.CompletedProcess, words: list[str]) -> None:
    """Exit 2, one `hapc: error:` line holding every word, and no traceback."""
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert result.returncode == 2, result.stderr
    assert "Traceback" not in result.stderr, result.stderr
    errors = [line for line in lines if line.startswith("hapc: error:")]
    assert len(errors) == 1 and len(lines) == 1, result.stderr
    for word in words:
        assert word in errors[0], (word, errors[0])
