"""The shipped model data are what tools/derive_reference_data.py derives from OpenSim's
gait10dof18musc model (with the importer of `hapc model import`) and walking motion in
../shared/reference (skipped when absent; the model files also need the opensim package)."""

import importlib.util
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from hapc_drake.config.data_files import models_dir
from hapc_drake.config.model_folder import BUNDLED_FILES
from hapc_drake.controller.reference_path import default_path
from hapc_drake.sim.muscle_geometry import load_geometry

ROOT = Path(__file__).resolve().parents[2]
REFERENCE = ROOT.parent / "shared" / "reference"
needs_reference = pytest.mark.skipif(
    not (REFERENCE / "subject01_walk_IK.mot").is_file(),
    reason="../shared/reference (OpenSim's gait10dof18musc and walking motion) not present")
HAS_OPENSIM = importlib.util.find_spec("opensim") is not None


@needs_reference
def test_derivation_reproduces_the_shipped_files(tmp_path):
    subprocess.run([sys.executable, str(ROOT / "tools" / "derive_reference_data.py"),
                    "--osim", str(REFERENCE / "gait10dof18musc.osim"),
                    "--motion", str(REFERENCE / "subject01_walk_IK.mot"),
                    "--out-dir", str(tmp_path)], check=True, capture_output=True)
    shipped = ["reference_path.csv", *(BUNDLED_FILES.values() if HAS_OPENSIM else ())]
    for name in shipped:
        assert (tmp_path / name).read_text() == (models_dir() / name).read_text(), name
    if not HAS_OPENSIM:
        pytest.skip("the model files need the opensim package (pip install '.[opensim]'); "
                    "the reference path was checked")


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
