"""The user's flow: `hapc protocol identify`, a recording (here `hapc identify --synthetic`),
`hapc identify` → a subject file that `hapc simulate` accepts, the figure and the report."""

import json
import shutil

import pytest

from hapc_drake.cli.main import main
from hapc_drake.config.data_files import models_dir, scenarios_dir
from hapc_drake.config.subject import load_subject

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
PILOT = models_dir() / "subjects" / "pilot.yaml"


@pytest.fixture(scope="module")
def flow(tmp_path_factory):
    """protocol → synthetic recording of the pilot's hamstrings_r → identify into my.yaml."""
    folder = tmp_path_factory.mktemp("identify")
    sched, rec, subject = folder / "sched.csv", folder / "rec.csv", folder / "my.yaml"
    # A shorter staircase at 50 Hz keeps the test quick; the tests are the paper's.
    assert main(["protocol", "identify", "--out", str(sched), "--step-us", "100",
                 "--rate-hz", "50"]) == 0
    assert main(["identify", "--synthetic", str(rec), "--muscle", "hamstrings_r",
                 "--schedule", str(sched), "--seed", "3", "--offset-n", "20"]) == 0
    return folder, rec, subject


def test_identify_writes_subject_figure_and_report(flow, capsys):
    folder, rec, subject = flow
    assert main(["identify", str(rec), "--muscle", "hamstrings_r", "--subject", str(subject),
                 "--starts", "2"]) == 0
    out = capsys.readouterr().out
    assert "parameter" in out and "t_rise_s" in out and "SE" in out
    assert "beta: not identifiable at one stimulation frequency" in out
    assert f"wrote muscles.hamstrings_r into {subject} (new file)" in out
    true = load_subject(PILOT).muscles["hamstrings_r"]
    got = load_subject(subject).muscles["hamstrings_r"]
    assert (got.joint, got.direction, got.model_muscle) == ("knee", "flexor", "bifemsh")
    for name in ("t_rise_s", "t_rec_s", "t_fat_s"):
        assert getattr(got, name) == pytest.approx(getattr(true, name), rel=0.05), name
    assert abs(got.u_thr_us - true.u_thr_us) < 100 and abs(got.u_sat_us - true.u_sat_us) < 100
    assert got.beta == true.beta  # held at the pilot's Table I value, and said so
    assert (folder / "rec.fit.png").read_bytes()[:8] == PNG_MAGIC
    report = json.loads((folder / "rec.fit.json").read_text())
    assert report["parameters"]["beta"]["status"] == "held"
    assert report["parameters"]["t_fat_s"]["status"] == "conditional"
    assert report["parameters"]["t_rise_s"]["se"] > 0
    assert report["beta_family"]["beta_range"][0] == 0.0
    assert report["subject_file"] == str(subject) and report["backup"] is None


def test_simulate_accepts_the_identified_subject(flow, tmp_path, capsys):
    folder, _, subject = flow
    if not subject.exists():
        pytest.skip("needs test_identify_writes_subject_figure_and_report")
    text = (scenarios_dir() / "high_low_error.yaml").read_text()
    text = text.replace("subject: pilot", f"subject: {subject.name}")
    start = text.index("channels:")
    end = text.index("]", start) + 1
    scenario = folder / "mine.yaml"
    scenario.write_text(text[:start] + "channels: [hamstrings_r]" + text[end:])
    assert main(["simulate", str(scenario), "--duration", "0.2", "--quiet",
                 "--out", str(tmp_path / "run")]) == 0
    assert "channels: hamstrings_r" in capsys.readouterr().out
    assert load_subject(tmp_path / "run" / "subject.yaml") == load_subject(subject)


def test_identify_into_an_existing_file_keeps_a_backup(flow, tmp_path, capsys):
    _, rec, _ = flow
    subject = tmp_path / "pilot.yaml"
    shutil.copy(PILOT, subject)
    old = load_subject(subject)
    assert main(["identify", str(rec), "--muscle", "hamstrings_r", "--subject", str(subject),
                 "--starts", "1", "--figure", str(tmp_path / "fit.png")]) == 0
    out = capsys.readouterr().out
    backups = list(tmp_path.glob("pilot.yaml.bak*"))
    assert backups == [tmp_path / "pilot.yaml.bak"]
    assert f"backup of the old file: {backups[0]}" in out
    assert load_subject(backups[0]) == old
    new = load_subject(subject)
    assert {k: v for k, v in new.muscles.items() if k != "hamstrings_r"} == {
        k: v for k, v in old.muscles.items() if k != "hamstrings_r"}
    assert (tmp_path / "fit.png").exists()


def test_bad_arguments_stop_cleanly(flow, tmp_path, capsys):
    folder, rec, _ = flow
    cases = [
        (["identify", "--synthetic", str(rec), "--muscle", "hamstrings_r"], "exists"),
        (["identify", "--synthetic", str(tmp_path / "x.csv"), "--muscle", "biceps_r"],
         "--muscle biceps_r: not in"),
        (["identify", str(rec), "--muscle", "hamstrings_r", "--subject", str(tmp_path / "s")],
         "must be a .yaml"),
        (["identify", str(rec), "--muscle", "biceps_r", "--subject", str(tmp_path / "s.yaml")],
         "muscles.biceps_r"),
        (["identify", str(tmp_path / "absent.csv"), "--muscle", "hamstrings_r",
          "--subject", str(tmp_path / "s.yaml")], "no such file"),
        (["identify", str(rec), "--muscle", "hamstrings_r", "--beta", "2",
          "--subject", str(tmp_path / "s.yaml")], "argument --beta: must be a finite number in"),
    ]
    for argv, message in cases:
        assert main(argv) == 2, argv
        err = capsys.readouterr().err
        assert err.startswith("hapc: error: ") and message in err, (argv, err)
    assert not (tmp_path / "s.yaml").exists()


@pytest.mark.parametrize("damage", ["spike", "no_response"])
def test_a_degenerate_fit_is_never_written(flow, tmp_path, capsys, damage):
    """A force spike that dominates the fit, or a recording without any force response: the
    fit is drawn and refused, and the subject file stays as it was."""
    _, recording, _ = flow
    lines = recording.read_text().splitlines()
    header, rows = lines[0], [line.split(",") for line in lines[1:]]
    if damage == "spike":
        rows[len(rows) // 2][2] = "1000000"
    else:
        rows = [[t, p, "0.0"] for t, p, _ in rows]
    bad = tmp_path / "bad.csv"
    bad.write_text("\n".join([header, *(",".join(r) for r in rows)]) + "\n")
    subject = tmp_path / "subject.yaml"
    shutil.copy(models_dir() / "subjects" / "pilot.yaml", subject)
    before = subject.read_bytes()
    capsys.readouterr()
    assert main(["identify", str(bad), "--muscle", "hamstrings_r", "--subject", str(subject),
                 "--starts", "1"]) == 2
    err = capsys.readouterr().err
    if damage == "spike":
        assert "not fit to use" in err and "was not changed" in err
    else:  # refused before the fit: the muscle did not respond
        assert "did not respond" in err
    assert subject.read_bytes() == before
