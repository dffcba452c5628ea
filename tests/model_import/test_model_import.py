"""`hapc model import`: a user's (scaled) OpenSim model as the subject. The importer's numbers are
checked against OpenSim's own (read back here with the opensim package) and against what a
uniform 1.1× OpenSim scaling must give; a subject using the import simulates; bad models and
bad `model:` fields say what is wrong. The OpenSim cases are skipped without the opensim package
or ../shared/reference (OpenSim's gait10dof18musc, CC BY 3.0)."""

import importlib.util
import json
import re
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from hapc_drake.body.plant import REFERENCE_HEIGHT_M, joint_inertias, model_for_computations
from hapc_drake.cli.main import main
from hapc_drake.config.data_files import models_dir
from hapc_drake.config.model_folder import BUNDLED_FILES, MODEL_FILES, MUSCLES_FILE, REPORT_FILE
from hapc_drake.config.subject import Subject, load_subject
from hapc_drake.config.typed_yaml import ConfigError
from hapc_drake.model_import.mass_properties import MassProperties, lump
from hapc_drake.sim.muscle_geometry import load_geometry, subject_geometry

REFERENCE = Path(__file__).resolve().parents[3] / "shared" / "reference"
OSIM = REFERENCE / "gait10dof18musc.osim"
needs_opensim = pytest.mark.skipif(
    importlib.util.find_spec("opensim") is None or not OSIM.is_file(),
    reason="needs the opensim package (pip install '.[opensim]') and "
    "../shared/reference/gait10dof18musc.osim")
GENERIC_MASS_KG = 75.1646  # gait10dof18musc's total
SCALE, SCALED_MASS_KG = 1.1, 90.0
EXO_MASS_KG = 2 * (3.0 + 2.5)  # the H3 links, ours
TORSO = "torso"  # welded to the pelvis in the plant, which is held: not in the SDF


def run(args: list[str], capsys) -> tuple[int, str, str]:
    """`hapc ARGS` as a user runs it: exit code, stdout, stderr."""
    code = main(args)
    out = capsys.readouterr()
    return code, out.out, out.err


@pytest.fixture(scope="module")
def opensim():
    import opensim

    opensim.Logger.setLevelString("error")
    return opensim


def _import(osim: Path, out: Path) -> dict:
    assert main(["model", "import", str(osim), "--out", str(out), "--quiet"]) == 0
    assert sorted(p.name for p in out.iterdir()) == sorted(MODEL_FILES)  # and no INCOMPLETE
    return json.loads((out / REPORT_FILE).read_text())


@pytest.fixture(scope="module")
def generic(tmp_path_factory):
    """gait10dof18musc imported: (folder, model.json)."""
    out = tmp_path_factory.mktemp("generic") / "imported"
    return out, _import(OSIM, out)


@pytest.fixture(scope="module")
def scaled(tmp_path_factory, opensim):
    """gait10dof18musc scaled by OpenSim (every body 1.1× in x, y, z; 90 kg, mass distribution
    kept) and imported: (osim file, folder, model.json)."""
    root = tmp_path_factory.mktemp("scaled")
    model = opensim.Model(str(OSIM))
    state = model.initSystem()
    scales = opensim.ScaleSet()
    for body in model.getBodySet():
        scale = opensim.Scale()
        scale.setSegmentName(body.getName())
        scale.setScaleFactors(opensim.Vec3(SCALE))
        scale.setApply(True)
        scales.cloneAndAppend(scale)
    assert model.scale(state, scales, True, SCALED_MASS_KG)
    osim = root / "scaled.osim"
    model.printToXML(str(osim))
    return osim, root / "imported", _import(osim, root / "imported")


def _moment_arm(opensim, osim: Path, muscle: str, coordinate: str, our_deg: float) -> float:
    """OpenSim's own moment arm (m) at our angle, in our sign (knee: −OpenSim's)."""
    model = opensim.Model(str(osim))
    state = model.initSystem()
    for c in model.getCoordinateSet():
        c.setValue(state, 0.0, False)
    sign = -1.0 if coordinate.startswith("knee") else 1.0
    coord = model.getCoordinateSet().get(coordinate)
    coord.setValue(state, sign * np.deg2rad(our_deg), False)
    model.realizePosition(state)
    return sign * model.getMuscles().get(muscle).computeMomentArm(state, coord)


CHECKED_ARMS = (("vasti_r", "knee_angle_r", "knee"), ("bifemsh_l", "knee_angle_l", "knee"),
                ("iliopsoas_r", "hip_flexion_r", "hip"), ("hamstrings_l", "hip_flexion_l", "hip"))


@needs_opensim
def test_import_reproduces_the_bundled_model(generic):
    folder, _ = generic
    for kind, bundled in BUNDLED_FILES.items():
        assert (folder / kind).read_text() == (models_dir() / bundled).read_text(), bundled


@needs_opensim
def test_report_is_what_opensim_says(generic, opensim):
    _, report = generic
    model = opensim.Model(str(OSIM))
    model.initSystem()
    assert report["total_mass_kg"] == pytest.approx(GENERIC_MASS_KG, abs=1e-9)
    for body in model.getBodySet():
        got = report["bodies"][body.getName()]
        assert got["mass_kg"] == pytest.approx(body.getMass(), rel=1e-9)
        np.testing.assert_allclose(got["com_m"], body.getMassCenter().to_numpy(), atol=1e-12)
        inertia = body.get_inertia()
        np.testing.assert_allclose(got["inertia_kg_m2"], [inertia.get(i) for i in range(6)],
                                   atol=1e-12)
    # joint locations, from the model's own definitions: the hip's offset frame, the knee's
    # translation functions at angle 0
    hip = opensim.PhysicalOffsetFrame.safeDownCast(
        model.getJointSet().get("hip_r").getParentFrame())
    np.testing.assert_allclose(report["joints"]["hip_r"]["location_in_parent_m"],
                               hip.get_translation().to_numpy(), atol=1e-12)
    transform = opensim.CustomJoint.safeDownCast(
        model.getJointSet().get("knee_l")).getSpatialTransform()
    knee = sum(transform.getTransformAxis(3 + i).getAxis().to_numpy()
               * transform.getTransformAxis(3 + i).getFunction().calcValue(opensim.Vector(1, 0.0))
               for i in range(3))
    np.testing.assert_allclose(report["joints"]["knee_l"]["location_in_parent_m"], knee,
                               atol=1e-9)
    for muscle, coordinate, joint in CHECKED_ARMS:
        for angle, arm in report["muscles"][muscle]["moment_arm_m"][joint][::4]:
            assert arm == pytest.approx(_moment_arm(opensim, OSIM, muscle, coordinate, angle),
                                        abs=1e-7), (muscle, angle)
    assert all(arm < 0 for _, arm in report["muscles"]["vasti_r"]["moment_arm_m"]["knee"])
    assert all(arm > 0 for _, arm in report["muscles"]["bifemsh_r"]["moment_arm_m"]["knee"])
    assert set(report["muscles"]["iliopsoas_r"]["moment_arm_m"]) == {"hip"}


@needs_opensim
def test_the_plant_is_the_imported_model(generic):
    folder, report = generic
    subject_file = folder.parent / "subject.yaml"
    subject_file.write_text(f"name: generic\nmass_kg: {GENERIC_MASS_KG}\nmodel: imported\n")
    subject = load_subject(subject_file)
    assert subject.model == str(folder)  # relative to the subject file
    plant, _ = model_for_computations(subject)
    torso = report["bodies"][TORSO]["mass_kg"]
    assert plant.CalcTotalMass(plant.CreateDefaultContext()) == pytest.approx(
        GENERIC_MASS_KG - torso + EXO_MASS_KG, rel=1e-5)


@needs_opensim
def test_import_follows_opensim_scaling(generic, scaled, opensim):
    osim, _, report = scaled
    _, base = generic
    ratio = SCALED_MASS_KG / GENERIC_MASS_KG
    assert report["total_mass_kg"] == pytest.approx(SCALED_MASS_KG, rel=1e-9)
    for name in ("femur_r", "tibia_l", "calcn_r"):
        assert report["bodies"][name]["mass_kg"] == pytest.approx(
            ratio * base["bodies"][name]["mass_kg"], rel=1e-9)
        np.testing.assert_allclose(report["bodies"][name]["com_m"],
                                   SCALE * np.array(base["bodies"][name]["com_m"]), atol=1e-9)
    for joint in ("hip_r", "knee_r", "ankle_l"):
        np.testing.assert_allclose(report["joints"][joint]["location_in_parent_m"],
                                   SCALE * np.array(base["joints"][joint]["location_in_parent_m"]),
                                   atol=1e-9)
    for muscle, coordinate, joint in CHECKED_ARMS:
        ours = np.array(report["muscles"][muscle]["moment_arm_m"][joint])
        np.testing.assert_allclose(
            ours[:, 1], SCALE * np.array(base["muscles"][muscle]["moment_arm_m"][joint])[:, 1],
            atol=2e-7)
        angle, arm = ours[5]
        assert arm == pytest.approx(_moment_arm(opensim, osim, muscle, coordinate, angle),
                                    abs=1e-7)


@needs_opensim
def test_a_subject_with_the_imported_model_simulates(scaled, tmp_path, capsys):
    _, folder, report = scaled
    pilot = (models_dir() / "subjects" / "pilot.yaml").read_text()
    subject_file = tmp_path / "subject.yaml"
    subject_file.write_text(re.sub(r"(?m)^mass_kg: .*$", f"mass_kg: {SCALED_MASS_KG}", pilot)
                            + f"model: {Path('..') / folder.parent.name / folder.name}\n")
    subject = load_subject(subject_file)
    assert capsys.readouterr().err == ""  # 90 kg is the model's: no warning
    plant, _ = model_for_computations(subject)
    femur = plant.GetBodyByName("femur_r")
    assert femur.default_mass() == pytest.approx(report["bodies"]["femur_r"]["mass_kg"],
                                                 rel=1e-5)  # not rescaled by height_m
    # OpenSim's uniform 1.1× at 90 kg is the bundled model scaled to 1.98 m and 90 kg
    np.testing.assert_allclose(
        joint_inertias(subject),
        joint_inertias(Subject(mass_kg=SCALED_MASS_KG, height_m=SCALE * REFERENCE_HEIGHT_M)),
        rtol=1e-6)
    vasti = subject_geometry(subject)["vasti"]
    np.testing.assert_allclose(vasti.moment_arm, SCALE * load_geometry()["vasti"].moment_arm,
                               atol=2e-7)
    out = tmp_path / "run"
    code, stdout, stderr = run(["simulate", "high_low_error", "--subject", str(subject_file),
                                "--duration", "3", "--out", str(out), "--quiet"], capsys)
    assert code == 0, stderr
    summary = json.loads((out / "summary.json").read_text())
    assert 0 < summary["whole_run"]["overall"]["rms_tracking_error_deg"] < 10
    assert f"model: {folder}" in (out / "subject.yaml").read_text()


@needs_opensim
def test_a_mass_far_from_the_models_is_warned_about_once(scaled, tmp_path, capsys):
    _, folder, _ = scaled
    subject_file = tmp_path / "light.yaml"
    subject_file.write_text(f"name: light\nmass_kg: 80\nmodel: {folder}\n")
    load_subject(subject_file)
    load_subject(subject_file)
    err = capsys.readouterr().err
    assert err.count("warning") == 1
    assert "mass_kg 80 kg differs by -11 % from the model's 90.00 kg" in err


@needs_opensim
def test_the_folder_is_new_or_kept_aside_and_a_lopsided_model_is_said(tmp_path, opensim,
                                                                       capsys):
    model = opensim.Model(str(OSIM))
    state = model.initSystem()
    scales = opensim.ScaleSet()
    scale = opensim.Scale()
    scale.setSegmentName("femur_l")
    scale.setScaleFactors(opensim.Vec3(1.05))
    scale.setApply(True)
    scales.cloneAndAppend(scale)
    assert model.scale(state, scales, True, -1.0)
    osim = tmp_path / "lopsided.osim"
    model.printToXML(str(osim))
    out = tmp_path / "m"
    code, _, err = run(["model", "import", str(osim), "--out", str(out), "--quiet"], capsys)
    assert code == 0
    assert "the left leg's muscles differ from the right's by up to" in err
    report = json.loads((out / REPORT_FILE).read_text())
    assert report["joints"]["knee_l"]["location_in_parent_m"][1] == pytest.approx(
        1.05 * report["joints"]["knee_r"]["location_in_parent_m"][1], rel=1e-9)
    code, _, err = run(["model", "import", str(osim), "--out", str(out), "--quiet"], capsys)
    assert code == 2 and "folder exists and is not empty" in err
    code, stdout, _ = run(["model", "import", str(osim), "--out", str(out), "--quiet",
                           "--force"], capsys)
    assert code == 0 and f"moved the existing {out} to" in stdout
    assert len(list(tmp_path.glob("m.old-*"))) == 1


def _edited(tmp_path: Path, edit) -> Path:
    """A copy of gait10dof18musc with `edit(root, parents)` applied to its XML."""
    tree = ET.parse(OSIM)
    root = tree.getroot()
    parents = {child: parent for parent in root.iter() for child in parent}
    edit(root, parents)
    out = tmp_path / "edited.osim"
    tree.write(out)
    return out


def _named(root: ET.Element, tag: str, name: str) -> ET.Element:
    return next(e for e in root.iter(tag) if e.get("name") == name)


def _remove(root, parents, *items: tuple[str, str]) -> None:
    for tag, name in items:
        element = _named(root, tag, name)
        parents[element].remove(element)


def _slider_hip(root, parents) -> None:
    _named(root, "PinJoint", "hip_r").tag = "SliderJoint"


def _hip_about_x(root, parents) -> None:
    """Both frames of the hip turned 90° about y: the femur is still parallel to the pelvis at 0,
    but flexion now turns it about the pelvis's x axis."""
    for frame in _named(root, "PinJoint", "hip_r").iter("PhysicalOffsetFrame"):
        frame.find("orientation").text = "0 1.5707963267948966 0"


BAD_MODELS = {
    "body": (lambda r, p: _remove(r, p, ("Body", "toes_r"), ("WeldJoint", "mtp_r")),
             "body toes_r missing; a gait10dof18musc-family model needs the bodies pelvis, "
             "femur_r"),
    "muscle": (lambda r, p: _remove(r, p, ("Millard2012EquilibriumMuscle", "vasti_r")),
               "muscle vasti_r missing; the FES muscles need iliopsoas, glut_max, vasti"),
    "joint type": (_slider_hip, "joint hip_r (pelvis to femur_r) is a SliderJoint; allowed: "
                   "PinJoint or CustomJoint with a rotational coordinate hip_flexion_r about z"),
    "axis": (_hip_about_x, "coordinate hip_flexion_r turns femur_r about [1, 0, 0] in pelvis's "
             "frame; allowed: PinJoint or CustomJoint"),
}


@needs_opensim
@pytest.mark.parametrize("case", sorted(BAD_MODELS))
def test_a_model_it_cannot_handle_is_named_in_one_line(case, tmp_path, capsys):
    edit, message = BAD_MODELS[case]
    osim = _edited(tmp_path, edit)
    code, _, err = run(["model", "import", str(osim), "--out", str(tmp_path / "m")], capsys)
    assert code == 2
    assert err.startswith(f"hapc: error: {osim}: {message}"), err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert not (tmp_path / "m").exists()  # refused before the folder is made


@needs_opensim
def test_a_file_that_is_no_model_is_refused(tmp_path, capsys):
    notes = tmp_path / "notes.osim"
    notes.write_text("walking, 1.8 m\n")
    code, _, err = run(["model", "import", str(notes), "--out", str(tmp_path / "m")], capsys)
    assert code == 2 and err.startswith(f"hapc: error: {notes}: OpenSim cannot read it")
    assert err.count("\n") == 1


def test_without_opensim_it_says_how_to_install(monkeypatch, tmp_path, capsys):
    monkeypatch.setitem(sys.modules, "opensim", None)  # `import opensim` now fails
    model = tmp_path / "model.osim"
    model.write_text("<OpenSimDocument/>\n")
    code, _, err = run(["model", "import", str(model), "--out", str(tmp_path / "m")], capsys)
    assert code == 2
    assert "needs the opensim package: pip install 'hapc-drake[opensim]'" in err
    assert not (tmp_path / "m").exists()
    code, _, err = run(["model", "import", str(tmp_path / "none.osim")], capsys)
    assert code == 2 and "none.osim: no such file" in err


def test_a_subject_model_folder_is_checked(tmp_path):
    subject = tmp_path / "subject.yaml"
    subject.write_text("name: s\nmodel: imported\n")
    with pytest.raises(ConfigError, match=r"subject.yaml: field 'model': must be a folder "
                       r"`hapc model import` wrote.*'imported'.*no such folder"):
        load_subject(subject)
    folder = tmp_path / "imported"
    folder.mkdir()
    for name in MODEL_FILES:
        if name != MUSCLES_FILE:
            (folder / name).write_text("")
    with pytest.raises(ConfigError, match=r"field 'model':.* has no muscles.yaml"):
        load_subject(subject)


def test_lumping_by_hand():
    point = MassProperties(1.0, np.zeros(3), np.zeros(6))
    eye = np.eye(3)
    two = lump([(point, eye, np.array([0.1, 0.0, 0.0])), (point, eye, np.array([-0.1, 0, 0]))])
    assert two.mass_kg == 2.0
    np.testing.assert_allclose(two.com_m, 0.0, atol=1e-15)
    np.testing.assert_allclose(two.inertia_kg_m2, [0, 0.02, 0.02, 0, 0, 0], atol=1e-15)
    # a body turned 90° about z swaps its x and y inertias; offset, it gains m·d² about y and z
    body = MassProperties(2.0, np.array([0.0, 0.0, 0.0]), np.array([1.0, 2.0, 3.0, 0, 0, 0]))
    turned = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    one = lump([(body, turned, np.zeros(3))])
    np.testing.assert_allclose(one.inertia_kg_m2, [2.0, 1.0, 3.0, 0, 0, 0], atol=1e-12)
    both = lump([(body, eye, np.zeros(3)), (point, eye, np.array([0.3, 0.0, 0.0]))])
    np.testing.assert_allclose(both.com_m, [0.1, 0, 0], atol=1e-15)
    # parallel axes: 2 kg at 0.1 m and 1 kg at 0.2 m from the centre add 0.02 + 0.04 about y, z
    np.testing.assert_allclose(both.inertia_kg_m2, [1.0, 2.06, 3.06, 0, 0, 0], atol=1e-12)
