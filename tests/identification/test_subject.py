"""Writing identified values into a subject file: created when absent (with the pilot's other
muscles), other muscles and fields untouched, one backup of the previous version, validated
before writing, round-trips."""

import dataclasses as dc
import shutil

import pytest

from hapc_drake.config.data_files import models_dir
from hapc_drake.config.subject import MuscleParams, load_subject
from hapc_drake.config.typed_yaml import ConfigError
from hapc_drake.identification.subject_update import base_entry, rounded, update_subject

PILOT = models_dir() / "subjects" / "pilot.yaml"
FITTED = dict(u_thr_us=112.34, u_sat_us=687.66, t_fat_s=55.5555, t_rec_s=61.2345,
              t_rise_s=0.201234, t_fall_s=0.14321, t_e_s=0.0123456, mu_min=0.0812345,
              beta=0.0747)


@pytest.mark.parametrize("channel, joint, direction, model", [
    ("quadriceps_r", "knee", "extensor", "vasti"),
    ("hamstrings_l", "knee", "flexor", "bifemsh"),
    ("hip_flexor_r", "hip", "flexor", "iliopsoas"),
    ("hip_extensor_l", "hip", "extensor", "glut_max"),
])
def test_new_file_gets_the_mapping_from_the_channel_name(tmp_path, channel, joint, direction,
                                                         model):
    file = tmp_path / "new.yaml"
    base, source = base_entry(channel, file)
    assert (base.joint, base.direction, base.model_muscle) == (joint, direction, model)
    assert base == dc.replace(load_subject(PILOT).muscles[channel], pw_cap_us=800.0)
    assert "pilot" in source
    update = update_subject(file, channel, dc.replace(base, **FITTED))
    assert update.backup is None
    loaded, pilot = load_subject(file), load_subject(PILOT)
    assert set(loaded.muscles) == set(pilot.muscles) and loaded.name == "new"
    assert loaded.muscles[channel] == update.muscle == rounded(dc.replace(base, **FITTED))
    assert {k: v for k, v in loaded.muscles.items() if k != channel} == {
        k: v for k, v in pilot.muscles.items() if k != channel}   # the pilot's until identified
    assert (loaded.mass_kg, loaded.sex) == (80.0, "unknown")
    text = file.read_text()
    assert "placeholders" in text and "start as the bundled pilot's" in text


def test_existing_file_keeps_other_muscles_and_fields_and_is_backed_up(tmp_path):
    file = tmp_path / "pilot.yaml"
    shutil.copy(PILOT, file)
    old_text = file.read_text()
    old = load_subject(file)
    base, source = base_entry("quadriceps_r", file)
    assert base == old.muscles["quadriceps_r"] and str(file) in source
    update = update_subject(file, "quadriceps_r",
                            dc.replace(base, **FITTED, recruitment=0.99, joint="hip"))
    assert update.backup is not None and update.backup.read_text() == old_text
    assert update.backup == tmp_path / "pilot.yaml.bak"
    new = load_subject(file)
    assert {k: v for k, v in new.muscles.items() if k != "quadriceps_r"} == {
        k: v for k, v in old.muscles.items() if k != "quadriceps_r"}
    q = new.muscles["quadriceps_r"]
    # Only the identified fields change (not joint, recruitment, ... passed in by mistake).
    assert (q.joint, q.recruitment, q.pw_cap_us) == ("knee", 0.15, 800.0)
    assert (q.u_thr_us, q.u_sat_us, q.t_fat_s, q.t_e_s, q.mu_min) == (
        112.3, 687.7, 55.56, 0.0123, 0.08123)
    assert (new.name, new.mass_kg, new.height_m) == (old.name, old.mass_kg, old.height_m)
    assert new.muscles["quadriceps_r"] == update.muscle              # round trip
    assert file.read_text().startswith("# The pilot subject")       # comments kept
    before_second = file.read_text()
    second = update_subject(file, "hamstrings_r", dc.replace(new.muscles["hamstrings_r"],
                                                             t_fat_s=70.0))
    assert second.backup == update.backup and second.backup.read_text() == before_second
    assert load_subject(file).muscles["quadriceps_r"] == update.muscle


def test_eight_updates_leave_one_backup_of_the_previous_version(tmp_path):
    file = tmp_path / "my.yaml"
    base, _ = base_entry("quadriceps_r", file)
    versions = []
    for i in range(8):
        versions.append(file.read_text() if file.exists() else None)
        update_subject(file, "quadriceps_r", dc.replace(base, **{**FITTED, "t_fat_s": 50.0 + i}))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["my.yaml", "my.yaml.bak"]
    assert (tmp_path / "my.yaml.bak").read_text() == versions[-1]
    assert load_subject(tmp_path / "my.yaml.bak").muscles["quadriceps_r"].t_fat_s == 56.0
    assert load_subject(file).muscles["quadriceps_r"].t_fat_s == 57.0
    assert file.read_text().count("hapc identify wrote muscles.quadriceps_r") == 8


def test_invalid_values_or_files_are_refused_untouched(tmp_path):
    file = tmp_path / "s.yaml"
    shutil.copy(PILOT, file)
    before = file.read_bytes()
    base = load_subject(file).muscles["quadriceps_r"]
    with pytest.raises(ConfigError, match=r"muscles.quadriceps_r.pw_cap_us"):
        update_subject(file, "quadriceps_r", dc.replace(base, u_thr_us=850.0, u_sat_us=900.0))
    broken = tmp_path / "broken.yaml"
    broken.write_text("name: x\nmass_kg: 5\n")
    with pytest.raises(ConfigError, match="mass_kg"):
        update_subject(broken, "quadriceps_r", MuscleParams())
    assert file.read_bytes() == before and broken.read_text() == "name: x\nmass_kg: 5\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["broken.yaml", "s.yaml"]  # no backup


def test_unknown_channel_names_are_refused(tmp_path):
    for bad in ("quadriceps", "biceps_r", "quadriceps_x"):
        with pytest.raises(ConfigError, match=r"_r or _l|one of \['hamstrings'"):
            base_entry(bad, tmp_path / "s.yaml")
