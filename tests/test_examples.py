"""The examples run as a user runs them, from a fresh folder, and write what they say."""

import csv
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_phi_e_study_runs_and_writes_its_table_and_figure(tmp_path):
    done = subprocess.run([sys.executable, str(ROOT / "examples" / "phi_e_study.py")],
                          cwd=tmp_path, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    out = tmp_path / "results" / "phi_e_study"
    rows = list(csv.DictReader((out / "phi_e_study.csv").open()))
    assert [(r["phi_e"], r["behaviour"]) for r in rows] == [
        (v, b) for v in ("0.8", "0.9", "0.95") for b in ("high_error", "low_error")]
    # forgetting less (φ_e up) keeps more stiffness, so the robot assists more in each half
    for behaviour in ("high_error", "low_error"):
        exo = [float(r["exo_nm"]) for r in rows if r["behaviour"] == behaviour]
        assert exo == sorted(exo), (behaviour, exo)
    assert (out / "phi_e_study.png").stat().st_size > 10_000
    assert all((out / f"phi_e_{v}" / "summary.json").is_file() for v in ("0.80", "0.90", "0.95"))
