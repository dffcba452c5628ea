"""The shipped model data are what tools/derive_reference_data.py derives from OpenSim's
gait10dof18musc facts and walking motion in ../shared/reference (skipped when absent)."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from hapc_drake.config.data_files import models_dir
from hapc_drake.controller.reference_path import default_path
from hapc_drake.sim.muscle_geometry import load_geometry

ROOT = Path(__file__).resolve().parents[1]
REFERENCE = ROOT.parent / "shared" / "reference"
needs_reference = pytest.mark.skipif(
    not (REFERENCE / "gait1018_facts.json").is_file(),
    reason="../shared/reference (OpenSim gait10dof18musc facts) not present")

SHIPPED = ("reference_path.csv", "muscles_gait1018.yaml", "segments_gait1018.yaml")


@needs_reference
def test_derivation_reproduces_the_shipped_files(tmp_path):
    subprocess.run([sys.executable, str(ROOT / "tools" / "derive_reference_data.py"),
                    "--facts", str(REFERENCE / "gait1018_facts.json"),
                    "--motion", str(REFERENCE / "subject01_walk_IK.mot"),
                    "--out-dir", str(tmp_path)], check=True, capture_output=True)
    for name in SHIPPED:
        assert (tmp_path / name).read_text() == (models_dir() / name).read_text(), name


def test_reference_path_is_a_gait_cycle_inside_the_h3_range():
    path = default_path()
    hip, knee = np.rad2deg(path.points.T)
    assert len(hip) == 100
    assert -30 < hip.min() < -15 and 20 < hip.max() < 30  # thigh angle from the vertical
    assert knee.min() > -5 and 60 < knee.max() < 75  # swing peak of healthy gait
    assert np.argmax(knee) > 60  # the swing peak is late in the cycle
    stance = knee[:50]
    assert stance.max() < 10  # the loading response is flattened


def test_muscle_moment_arm_signs():
    g = load_geometry()
    mid = {name: np.interp(0.3, m.angles, m.moment_arm) for name, m in g.items()}
    assert mid["iliopsoas"] > 0 and mid["bifemsh"] > 0  # flexors
    assert mid["glut_max"] < 0 and mid["vasti"] < 0  # extensors
    assert {"iliopsoas", "glut_max", "vasti", "bifemsh"} <= set(g)
