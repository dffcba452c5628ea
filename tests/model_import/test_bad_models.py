"""Imported models are inputs: a battery of bad OpenSim models and damaged model folders through
the `hapc` command as a user runs it (a subprocess). Each is refused with exit code 2 and one
`hapc: error:` line naming the file, the field and what is allowed, no traceback, and nothing
written: no --out folder, no opensim.log in the working folder, no results. The OpenSim cases
(and the folders, which an import of OpenSim's gait10dof18musc makes) are skipped without the
opensim package or ../shared/reference."""

import importlib.util
import os
import re
import shutil
import subprocess
import sys
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from hapc_drake.config import model_files as folder_check
from hapc_drake.config import model_plausibility as plausibility
from hapc_drake.config.data_files import SOURCE_ROOT, models_dir
from hapc_drake.config.subject import load_subject
from hapc_drake.config.typed_yaml import Checker, ConfigError
from tests.helpers import assert_refused

REFERENCE = SOURCE_ROOT.parent / "shared" / "reference"
OSIM = REFERENCE / "gait10dof18musc.osim"
needs_opensim = pytest.mark.skipif(
    importlib.util.find_spec("opensim") is None or not OSIM.is_file(),
    reason="needs the opensim package (pip install '.[opensim]') and "
    "../shared/reference/gait10dof18musc.osim")
SCENARIO = (SOURCE_ROOT / "scenarios" / "high_low_error.yaml").read_text().replace(
    "subject: pilot", "subject: subject.yaml", 1)
PILOT = (models_dir() / "subjects" / "pilot.yaml").read_text()
SUBJECT = re.sub(r"(?m)^mass_kg: .*$", "mass_kg: 75.1646", PILOT) + "model: m\n"
REFUSED_WITHIN_S = 30.0  # a refusal comes before the run: the command's start-up, not a run


def hapc(*args: str, cwd: Path, python: list[str] | None = None) -> subprocess.CompletedProcess:
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1"}
    command = python or [sys.executable, "-m", "hapc_drake.cli"]
    return subprocess.run([*command, *args], cwd=cwd, env=env, capture_output=True, text=True,
                          timeout=300)


def contents(folder: Path) -> dict[str, bytes]:
    """Every file under `folder`, by relative path."""
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*"))
            if p.is_file()}


# --- bad OpenSim models: `hapc model import` -----------------------------------------------------

def _element(root: ET.Element, tag: str, name: str) -> ET.Element:
    return next(e for e in root.iter(tag) if e.get("name") == name)


def _set(tag: str, name: str, prop: str, text: str):
    def edit(root: ET.Element) -> None:
        _element(root, tag, name).find(prop).text = text
    return edit


def _hip_translation(text: str):
    def edit(root: ET.Element) -> None:
        hip = _element(root, "PinJoint", "hip_r")
        next(f for f in hip.iter("PhysicalOffsetFrame") if f.get("name") == "pelvis_offset"
             ).find("translation").text = text
    return edit


MUSCLE = "Millard2012EquilibriumMuscle"
# (case, the edit of gait10dof18musc's XML, the words the error must hold)
OSIM_CASES = [
    ("massless_thigh", _set("Body", "femur_r", "mass", "0"),
     ["femur_r.mass", "in [0.01, 150] kg", "(got 0.0)"]),
    ("a_billion_kg_torso", _set("Body", "torso", "mass", "1e9"),
     ["torso.mass", "in [0.01, 150] kg", "1000000000.0"]),
    ("negative_inertia", _set("Body", "tibia_l", "inertia", "-0.0504 0.0051 0.0511 0 0 0"),
     ["tibia_l.inertia", "positive definite", "-0.0504"]),
    ("nan_inertia", _set("Body", "femur_r", "inertia", "NaN 0.0351 0.1412 0 0 0"),
     ["femur_r.inertia", "6 finite numbers", "nan"]),
    ("inertia_breaking_the_triangle_inequality",
     _set("Body", "femur_r", "inertia", "0.01 0.01 0.1412 0 0 0"),
     ["femur_r.inertia", "triangle inequality", "0.1412"]),
    ("negative_muscle_force", _set(MUSCLE, "vasti_r", "max_isometric_force", "-5000"),
     ["vasti_r.max_isometric_force", "in [1, 20000] N", "-5000.0"]),
    ("terawatt_muscle", _set(MUSCLE, "bifemsh_l", "max_isometric_force", "1e12"),
     ["bifemsh_l.max_isometric_force", "in [1, 20000] N"]),
    ("pennation_of_69_degrees", _set(MUSCLE, "vasti_l", "pennation_angle_at_optimal", "1.2"),
     ["vasti_l.pennation_angle_at_optimal", "(0 to 60°)"]),  # OpenSim itself takes < 90°
    ("hip_five_metres_down", _hip_translation("-0.0707 -5 0.0835"),
     ["hip_r.location_in_parent", "in [-1, 1] m"]),
]


@pytest.fixture(scope="module")
def reference_xml() -> bytes:
    return OSIM.read_bytes()


def _write_edited(reference_xml: bytes, edit, out: Path) -> Path:
    root = ET.fromstring(reference_xml)
    edit(root)
    ET.ElementTree(root).write(out)
    return out


@needs_opensim
@pytest.mark.parametrize(("case", "edit", "words"), OSIM_CASES, ids=[c[0] for c in OSIM_CASES])
def test_an_absurd_model_is_refused_before_anything_is_written(tmp_path, reference_xml, case,
                                                                edit, words):
    osim = _write_edited(reference_xml, edit, tmp_path / "bad.osim")
    before = contents(tmp_path)
    result = hapc("model", "import", "bad.osim", "--out", "m", "--quiet", cwd=tmp_path)
    assert_refused(result, ["bad.osim: field", *words])
    assert contents(tmp_path) == before  # no m/, no opensim.log
    assert osim.is_file()


def _deep(path: Path, depth: int) -> Path:
    path.write_text('<?xml version="1.0"?>\n<OpenSimDocument Version="40000"><Model name="x">'
                    + "<a>" * depth + "</a>" * depth + "</Model></OpenSimDocument>\n")
    return path


@needs_opensim
def test_a_pathologically_nested_model_is_refused_not_crashed(tmp_path):
    _deep(tmp_path / "deep.osim", 200_000)
    before = contents(tmp_path)
    result = hapc("model", "import", "deep.osim", "--out", "m", "--quiet", cwd=tmp_path)
    assert_refused(result, ["deep.osim: field '<top>'", "nested at most 100 levels deep"])
    assert contents(tmp_path) == before


@needs_opensim
def test_a_crash_inside_opensim_is_an_error_line(tmp_path):
    """Without the nesting check OpenSim's reader overflows its stack on this file (the stack
    held to 2 MB here, which the reader process inherits, so that it overflows soon): the
    child process it runs in dies of a signal, and the command says so in one line."""
    _deep(tmp_path / "deep.osim", 50_000)
    before = contents(tmp_path)
    python = [sys.executable, "-c",
              "import resource, sys; _, hard = resource.getrlimit(resource.RLIMIT_STACK); "
              "soft = 2 << 20 if hard == resource.RLIM_INFINITY else min(2 << 20, hard); "
              "resource.setrlimit(resource.RLIMIT_STACK, (soft, hard)); "
              "from hapc_drake.config import model_plausibility as plausibility; "
              "plausibility.XML_DEPTH_LIMIT = 10**9; from hapc_drake.cli.main import main; "
              "sys.exit(main())"]
    result = hapc("model", "import", "deep.osim", "--out", "m", "--quiet", cwd=tmp_path,
                  python=python)
    assert_refused(result, ["deep.osim: OpenSim could not read it (the reader process died: "
                            "signal "])
    assert contents(tmp_path) == before


# --- damaged model folders: a subject's `model:` in `hapc simulate` -----------------------------

@pytest.fixture(scope="module")
def imported(tmp_path_factory) -> Path:
    """gait10dof18musc imported once (the command as a user runs it, in a working folder that
    it must leave as it was: no opensim.log)."""
    work = tmp_path_factory.mktemp("import")
    result = hapc("model", "import", str(OSIM), "--out", "m", "--quiet", cwd=work)
    assert result.returncode == 0, result.stderr
    assert sorted(p.name for p in work.iterdir()) == ["m"]
    return work / "m"


def _replace(old: str, new: str, count: int = 1):
    def edit(text: str) -> str:
        assert old in text, old
        return text.replace(old, new, count)
    return edit


def _sub(pattern: str, new: str):
    def edit(text: str) -> str:
        edited, n = re.subn(pattern, new, text, count=1, flags=re.S)
        assert n == 1, pattern
        return edited
    return edit


def _cut_half(text: str) -> str:
    return text[:len(text) // 2]


# (case, file, its edit, the words the error must hold besides the file's name): through
# the command; FOLDER_DETAILS: the same checks, by loading the subject in this process
FOLDER_CASES = [
    ("muscles_not_yaml", "muscles.yaml", _replace("muscles:\n", "muscles: [\n"),
     ["field '<top>'", "not valid YAML"]),
    ("muscle_parameter_missing", "muscles.yaml", _replace("    tendon_slack_length_m: 0.136\n", ""),
     ["muscles.vasti.tendon_slack_length_m", "missing", "[0.005, 1] m"]),
    ("muscle_force_nan", "muscles.yaml", _replace("max_isometric_force_n: 5000.0",
                                                  "max_isometric_force_n: .nan"),
     ["muscles.vasti.max_isometric_force_n", "finite"]),
    ("muscle_force_absurd", "muscles.yaml", _replace("max_isometric_force_n: 804.0",
                                                     "max_isometric_force_n: 1.0e+12"),
     ["muscles.bifemsh.max_isometric_force_n", "in [1, 20000] N"]),
    ("segments_not_yaml", "segments.yaml", _replace("segments:\n", "segments: {\n"),
     ["field '<top>'", "not valid YAML"]),
    ("segment_mass_missing", "segments.yaml", _replace("    mass_kg: 9.3014\n", ""),
     ["segments.femur.mass_kg", "missing", "[0.01, 150] kg"]),
    ("segment_inertia_nan", "segments.yaml", _replace("iyy: 0.0351", "iyy: .nan"),
     ["segments.femur.inertia_kgm2.iyy", "finite"]),
    ("segment_massless", "segments.yaml", _replace("    mass_kg: 3.7075\n", "    mass_kg: 0.0\n"),
     ["segments.tibia.mass_kg", "in [0.01, 150] kg", "0.0"]),
    ("sdf_not_xml", "leg_h3.sdf", _cut_half, ["field '<top>'", "not valid XML"]),
    ("sdf_mass_nan", "leg_h3.sdf", _replace("<mass>9.3014</mass>", "<mass>nan</mass>"),
     ["link[femur_r].inertial.mass", "a finite number"]),
    ("sdf_mass_absurd", "leg_h3.sdf", _replace("<mass>3.7075</mass>", "<mass>1e9</mass>"),
     ["link[tibia_r].inertial.mass", "in [0.01, 150] kg"]),
    ("sdf_without_an_ankle", "leg_h3.sdf", _sub(r'<joint name="ankle_r".*?</joint>', ""),
     ["joint[ankle_r]", "missing", "import the model again"]),
    ("sdf_nested_pathologically", "leg_h3.sdf",
     _replace("</model>", "<a>" * 100_000 + "</a>" * 100_000 + "</model>"),
     ["field '<top>'", "nested at most 100 levels deep"]),
    ("report_bare_nan", "model.json", _replace('"total_mass_kg": 75.1646',
                                               '"total_mass_kg": NaN'),
     ["field 'total_mass_kg'", "finite number (got NaN, which is not JSON)"]),
    ("report_not_json", "model.json", _cut_half, ["field '<top>'", "not valid JSON"]),
    ("report_total_missing", "model.json", _replace('"total_mass_kg": 75.1646,', ""),
     ["total_mass_kg", "missing", "[10, 300] kg"]),
    ("report_body_mass_absurd", "model.json", _replace('"mass_kg": 9.3014',
                                                       '"mass_kg": 1000000000.0'),
     ["bodies.femur_r.mass_kg", "in [0.01, 150] kg"]),
]
FOLDER_DETAILS = [
    ("moment_arm_absurd", "muscles.yaml", _sub(r"(vasti:.*?moment_arm_m: \[)[-0-9.]+",
                                               r"\g<1>-3.5"),
     ["muscles.vasti.joints[0].moment_arm_m", "in [-0.2, 0.2] m at every angle", "-3.5 at -10°"]),
    ("sweep_one_short", "muscles.yaml", _sub(r"(vasti:.*?mtu_length_m: \[)[-0-9.]+, ", r"\g<1>"),
     ["muscles.vasti.joints[0].mtu_length_m", "14 numbers (one per angle)"]),
    ("muscle_renamed", "muscles.yaml", _replace("  vasti:\n", "  vasty:\n"),
     ["muscles.vasty", "one of the FES muscles"]),
    ("path_point_on_a_foot", "muscles.yaml", _replace("{body: tibia_r,", "{body: calcn_r,"),
     ["path_points[", ".body", "pelvis, femur_r, tibia_r"]),
    ("segment_inertia_impossible", "segments.yaml", _replace("ixx: 0.1339", "ixx: 0.01"),
     ["segments.femur.inertia_kgm2", "triangle inequality"]),
    ("thigh_collapsed", "segments.yaml", _sub(r"knee_in_femur_m: \[[^]]*\]",
                                              "knee_in_femur_m: [0.0, 0.0, 0.0]"),
     ["joints.knee_in_femur_m", "thigh length (|y|) in [0.1, 1] m"]),
    ("sdf_link_missing", "leg_h3.sdf", _replace('<link name="foot_l">', '<link name="foot_x">'),
     ["link[foot_l]", "missing"]),
    ("sdf_inertia_negative", "leg_h3.sdf", _replace("<ixx>0.1339</ixx>", "<ixx>-0.1339</ixx>"),
     ["link[femur_r].inertial.inertia", "positive definite"]),
    ("sdf_knee_axis_flipped", "leg_h3.sdf", _replace("<xyz>0 0 -1</xyz>", "<xyz>0 0 1</xyz>"),
     ["joint[knee_r].axis.xyz", "0 0 -1 (the plant's flexion axis)"]),
    ("report_infinity_in_a_list", "model.json", _replace("[0.1339, 0.0351,",
                                                         "[Infinity, 0.0351,"),
     ["bodies.femur_r.inertia_kg_m2[0]", "not JSON"]),
    ("report_repeated_key", "model.json", _replace('"total_mass_kg": 75.1646,',
                                                   '"total_mass_kg": 75.1646, "total_mass_kg": 1,'),
     ["field '<top>'", "duplicate key 'total_mass_kg'"]),
]


@needs_opensim
@pytest.mark.parametrize(("case", "name", "edit", "words"), FOLDER_CASES,
                         ids=[c[0] for c in FOLDER_CASES])
def test_a_damaged_model_folder_is_refused_before_the_run(tmp_path, imported, case, name, edit,
                                                          words):
    folder = tmp_path / "m"
    shutil.copytree(imported, folder)
    (folder / name).write_text(edit((folder / name).read_text()))
    (tmp_path / "subject.yaml").write_text(SUBJECT)
    (tmp_path / "s.yaml").write_text(SCENARIO)
    before = contents(tmp_path)
    start = time.monotonic()
    result = hapc("simulate", "s.yaml", "--duration", "0.5", "--out", "out", cwd=tmp_path)
    elapsed = time.monotonic() - start
    assert_refused(result, [f"{folder / name}: field", *words, "(the model of "])
    assert contents(tmp_path) == before  # no out/, nothing changed
    assert "simulating" not in result.stdout + result.stderr
    assert elapsed < REFUSED_WITHIN_S


@needs_opensim
@pytest.mark.parametrize(("case", "name", "edit", "words"), FOLDER_DETAILS,
                         ids=[c[0] for c in FOLDER_DETAILS])
def test_what_a_damaged_folder_is_refused_for(tmp_path, imported, case, name, edit, words):
    folder = tmp_path / "m"
    shutil.copytree(imported, folder)
    (folder / name).write_text(edit((folder / name).read_text()))
    (tmp_path / "subject.yaml").write_text(SUBJECT)
    with pytest.raises(ConfigError) as err:
        load_subject(tmp_path / "subject.yaml")
    message = str(err.value)
    assert message.startswith(f"{folder / name}: field ") and "\n" not in message
    for word in words:
        assert word in message, (word, message)


@needs_opensim
def test_the_undamaged_folder_runs(tmp_path, imported):
    """The control: the same copy, subject and scenario, undamaged, simulate."""
    shutil.copytree(imported, tmp_path / "m")
    (tmp_path / "subject.yaml").write_text(SUBJECT)
    (tmp_path / "s.yaml").write_text(SCENARIO)
    result = hapc("simulate", "s.yaml", "--duration", "0.5", "--out", "out", "--quiet",
                  "--no-animation", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert (tmp_path / "out" / "summary.json").is_file()


# --- the checks themselves (no OpenSim needed) --------------------------------------------------

def test_the_bundled_model_files_pass_the_checks():
    """models/ holds the same kinds of file as an import folder (the same importer wrote them)."""
    folder_check.check_sdf(models_dir() / "leg_h3.sdf")
    folder_check.check_muscles(models_dir() / "muscles_gait1018.yaml")
    folder_check.check_segments(models_dir() / "segments_gait1018.yaml")


@pytest.mark.parametrize(("values", "mass", "words"), [
    ([1e-4, 2e-4, 1e-4, 0, 0, 0], 0.2166, None),  # gait10dof18musc's toes: the equality holds
    ([1.0, 1.0, 1.0, 0, 0, 0], 0.5, "at most mass × (1 m)² = 0.5 kg·m²"),
    ([0.1, 0.1, 0.1, 0.2, 0.0, 0.0], 1.0, "positive definite"),
    ([0.1, 0.1, 0.1, 0.0, 0.0], 1.0, "6 finite numbers"),
    ([0.1, 0.1, float("inf"), 0, 0, 0], 1.0, "6 finite numbers"),
    ([0.01, 0.02, 0.04, 0, 0, 0], 1.0, "triangle inequality"),
])
def test_inertia_checks(values, mass, words):
    check = Checker("x.osim", "toes_r")
    if words is None:
        plausibility.inertia(check, "inertia", values, mass)
        return
    with pytest.raises(ConfigError, match=re.escape(words)) as err:
        plausibility.inertia(check, "inertia", values, mass)
    assert str(err.value).startswith("x.osim: field 'toes_r.inertia': must ")


def test_the_report_is_read_as_strict_json(tmp_path):
    report = tmp_path / "model.json"
    report.write_text('{"source": {}, "total_mass_kg": 1e999}')  # Python reads inf: refused
    with pytest.raises(ConfigError, match=r"field 'total_mass_kg': must be a number in "
                       r"\[10, 300\] kg \(got inf\)"):
        folder_check.check_report(report)
    report.write_text('{"bodies": {"a": [1, -Infinity]}}')
    with pytest.raises(ConfigError, match=r"field 'bodies.a\[1\]': must be a finite number \(got "
                       r"-Infinity, which is not JSON\)"):
        folder_check.read_report(report)
    report.write_text("[" * 100_000 + "]" * 100_000)
    with pytest.raises(ConfigError, match="nested too deeply"):
        folder_check.read_report(report)


@needs_opensim
def test_a_reader_that_hangs_is_stopped(monkeypatch):
    """OpenSim that does not answer within the reader's time is stopped, with one message."""
    from hapc_drake.cli.common import CommandError
    from hapc_drake.model_import import reader_process

    monkeypatch.setattr(reader_process, "READ_TIMEOUT_S", 0.05)  # shorter than any read
    with pytest.raises(CommandError, match="did not finish reading it within 0.05 s"):
        reader_process.read_osim_isolated(REFERENCE / "gait10dof18musc.osim")
