"""Every results folder's motion.mot and controls.sto: the values of ticks.csv in
gait10dof18musc's names and signs, read back with OpenSim's own TimeSeriesTable and played on
the model (every coordinate inside its range) where the `opensim` package and the model file
are at hand (issue 12, part 1)."""

import csv
from pathlib import Path

import numpy as np
import pytest

from hapc_drake.cli.main import main
from hapc_drake.results.opensim_files import COORDINATES

MODEL = Path(__file__).resolve().parents[2].parent / "shared" / "reference" / "gait10dof18musc.osim"


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp("osim") / "run"
    assert main(["simulate", "high_low_error", "--duration", "3", "--out", str(out),
                 "--quiet"]) == 0
    with (out / "ticks.csv").open(newline="") as f:
        ticks = list(csv.DictReader(f))
    return out, ticks


def read_storage(path: Path) -> tuple[dict[str, str], list[str], np.ndarray]:
    """Header fields, column labels and data of a Storage file, read by hand."""
    lines = path.read_text().splitlines()
    end = lines.index("endheader")
    header = dict(line.split("=", 1) for line in lines[1:end])
    labels = lines[end + 1].split("\t")
    return header, labels, np.loadtxt(lines[end + 2:], delimiter="\t", ndmin=2)


def test_motion_holds_the_ticks_in_the_models_coordinates(run):
    out, ticks = run
    header, labels, data = read_storage(out / "motion.mot")
    assert header["inDegrees"] == "yes" and int(header["nRows"]) == len(ticks) == len(data)
    assert labels == ["time", *COORDINATES]
    col = {name: data[:, i] for i, name in enumerate(labels)}
    np.testing.assert_allclose(col["time"], [float(r["time"]) for r in ticks], atol=1e-9)
    for side, leg in (("r", "right"), ("l", "left")):
        hip = [float(r[f"q_{leg}_hip"]) for r in ticks]
        knee = [float(r[f"q_{leg}_knee"]) for r in ticks]
        np.testing.assert_allclose(col[f"hip_flexion_{side}"], hip, rtol=1e-5, atol=1e-4)
        np.testing.assert_allclose(col[f"knee_angle_{side}"], -np.array(knee), rtol=1e-5,
                                   atol=1e-4)  # OpenSim's knee angle is −flexion
        assert np.all(col[f"ankle_angle_{side}"] == 0.0)
    assert np.all(col["pelvis_ty"] == 0.95) and np.all(col["pelvis_tilt"] == 0.0)


def test_controls_hold_the_exo_torques_and_the_muscles(run):
    out, ticks = run
    header, labels, data = read_storage(out / "controls.sto")
    assert header["inDegrees"] == "no"
    col = {name: data[:, i] for i, name in enumerate(labels)}
    np.testing.assert_allclose(col["exo_hip_flexion_r"],
                               [float(r["exo_torque_right_hip"]) for r in ticks], atol=1e-4)
    np.testing.assert_allclose(col["exo_knee_angle_l"],
                               [-float(r["exo_torque_left_knee"]) for r in ticks], atol=1e-4)
    # quadriceps_r drives vasti_r (Table I: u_thr 100 µs, u_sat 700 µs)
    pw = np.array([float(r["pw_quadriceps_r"]) for r in ticks])
    expected = np.where(pw > 0, np.clip((pw - 100.0) / 600.0, 0, 1), 0.0)
    np.testing.assert_allclose(col["vasti_r"], expected, atol=1e-6)
    np.testing.assert_allclose(col["/forceset/vasti_r/activation"],
                               [float(r["act_quadriceps_r"]) for r in ticks], atol=1e-6)
    for muscle in ("iliopsoas_l", "glut_max_r", "bifemsh_l"):
        assert muscle in col and f"/forceset/{muscle}/activation" in col


def test_opensim_reads_the_files_and_plays_the_motion_on_its_model(run):
    opensim = pytest.importorskip("opensim", reason="the opensim package is not installed")
    if not MODEL.is_file():
        pytest.skip(f"{MODEL} not present")
    out, ticks = run
    motion = opensim.TimeSeriesTable(str(out / "motion.mot"))
    assert list(motion.getColumnLabels()) == list(COORDINATES)
    assert motion.getNumRows() == len(ticks)
    assert motion.getTableMetaDataAsString("inDegrees") == "yes"
    controls = opensim.TimeSeriesTable(str(out / "controls.sto"))
    assert "vasti_r" in list(controls.getColumnLabels())
    model = opensim.Model(str(MODEL))
    state = model.initSystem()
    coordinates = {c.getName(): c for c in model.getCoordinateSet()}
    assert set(COORDINATES) <= set(coordinates)
    for row in range(0, motion.getNumRows(), 10):
        values = motion.getRowAtIndex(row)
        for i, name in enumerate(COORDINATES):
            c = coordinates[name]
            value = values[i]
            if c.getMotionType() == opensim.Coordinate.Rotational:
                value = np.deg2rad(value)
            assert c.getRangeMin() <= value <= c.getRangeMax(), (name, values[i])
            c.setValue(state, value, False)
        model.realizePosition(state)
