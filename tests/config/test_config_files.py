"""Scenario and subject files: bad input is refused by load_scenario, before anything runs,
with a message naming the file, the dotted field and what is allowed; good input loads exactly."""

import dataclasses as dc
from pathlib import Path

import pytest
from pydrake.common.yaml import yaml_dump_typed, yaml_load_typed

from hapc_drake.config.command import fields_table
from hapc_drake.config.data_files import SOURCE_ROOT, models_dir, scenarios_dir
from hapc_drake.config.scenario import ControllerConfig, Scenario, load_scenario
from hapc_drake.config.subject import MuscleParams, Subject, load_subject
from hapc_drake.config.typed_yaml import ConfigError, unranged_numbers

BUNDLED_SCENARIO = scenarios_dir() / "high_low_error.yaml"
PILOT = models_dir() / "subjects" / "pilot.yaml"
SCENARIO_TEXT = BUNDLED_SCENARIO.read_text()
SUBJECT_TEXT = PILOT.read_text()
CHANNELS = ["hip_flexor_r", "hip_extensor_r", "quadriceps_r", "hamstrings_r",
            "hip_flexor_l", "hip_extensor_l", "quadriceps_l", "hamstrings_l"]
# Model muscles' FES responses, as in the paper's Table I:
#   u_thr, u_sat (µs), T_fat, T_rec, T_rise, T_fall, T_e (s), mu_min, beta
TABLE_I = {
    "quadriceps_r": (100, 700, 57.01, 59.87, 0.2071, 0.1370, 0.0, 0.07, 0.0747),
    "hamstrings_r": (250, 600, 64.34, 65.27, 0.2440, 0.0829, 0.06, 0.13, 0.1493),
    "quadriceps_l": (200, 600, 36.05, 69.56, 0.1428, 0.2533, 0.0, 0.17, 0.2453),
    "hamstrings_l": (250, 550, 44.58, 105.19, 0.1963, 0.1797, 0.002, 0.14, 0.2347),
}
TABLE_I_FIELDS = ("u_thr_us", "u_sat_us", "t_fat_s", "t_rec_s", "t_rise_s", "t_fall_s",
                  "t_e_s", "mu_min", "beta")


def edited(text: str, old: str, new: str, count: int = 1) -> str:
    """`text` with `old` replaced by `new`; fails if `old` is absent (no silent no-op edits)."""
    assert old in text, f"test setup: {old!r} not in the bundled file"
    return text.replace(old, new, count)


def write(folder: Path, name: str, text: str) -> Path:
    path = folder / name
    path.write_text(text)
    return path


def scenario_file(tmp_path: Path, old: str = "", new: str = "", count: int = 1,
                  text: str = SCENARIO_TEXT) -> Path:
    """The bundled scenario with one edit, written into tmp_path."""
    return write(tmp_path, "scenario.yaml", edited(text, old, new, count) if old else text)


def with_subject_file(tmp_path: Path, old: str = "", new: str = "", count: int = 1) -> Path:
    """The bundled scenario pointing at `my_subject.yaml` beside it: pilot.yaml with one edit."""
    write(tmp_path, "my_subject.yaml",
          edited(SUBJECT_TEXT, old, new, count) if old else SUBJECT_TEXT)
    return scenario_file(tmp_path, "subject: pilot", "subject: my_subject.yaml")


def assert_config_error(scenario: Path, field: str, *fragments: str,
                        bad_file: Path | None = None) -> ConfigError:
    """load_scenario(scenario) raises ConfigError about `field` of `bad_file` (default: the
    scenario) whose message holds the file, the field and each fragment (allowed values)."""
    bad_file = scenario if bad_file is None else bad_file
    with pytest.raises(ConfigError) as info:
        load_scenario(str(scenario))
    err, message = info.value, str(info.value)
    assert Path(err.file) == bad_file, message
    assert err.field == field, message
    assert message.startswith(f"{bad_file}: field '{field}': "), message
    for fragment in fragments:
        assert fragment in message, f"{fragment!r} not in {message!r}"
    return err


# --- unknown keys -----------------------------------------------------------------------------


def test_unknown_top_level_key(tmp_path):
    path = scenario_file(tmp_path, "seed: 1", "seed: 1\nbogus: 3")
    allowed = ", ".join(f.name for f in dc.fields(Scenario))
    assert allowed == ("name, description, subject, seed, duration_s, channels, variants, "
                       "reported_changes_percent, controller, human, plant, treadmill, "
                       "true_muscle_overrides, rig")
    assert_config_error(path, "bogus", f"unknown key; allowed keys here: {allowed}")


def test_unknown_nested_key_lists_allowed_keys(tmp_path):
    path = scenario_file(tmp_path, "variant: HAPC", "variant: HAPC\n  phi_x: 0.5")
    err = assert_config_error(path, "controller.phi_x", "unknown key; allowed keys here: ")
    allowed = str(err).split("allowed keys here: ")[1].split(", ")
    assert allowed == [f.name for f in dc.fields(ControllerConfig)]
    assert "phi_f" in allowed and "phi_e" in allowed


def test_unknown_key_inside_a_list_names_the_index(tmp_path):
    path = scenario_file(tmp_path, "amplitude_deg: -3.0}", "amplitude_deg: -3.0, foo: 1}")
    assert_config_error(path, "human.behaviours[1].deviations[0].foo",
                        "unknown key; allowed keys here: joint, phase, width, amplitude_deg")


def test_unknown_key_in_a_subject_muscle(tmp_path):
    path = with_subject_file(tmp_path, "mu_min: 0.13,", "mu_min: 0.13, mu_max: 1,")
    allowed = ", ".join(f.name for f in dc.fields(MuscleParams))
    assert_config_error(path, "muscles.hamstrings_r.mu_max",
                        f"unknown key; allowed keys here: {allowed}",
                        bad_file=tmp_path / "my_subject.yaml")


def test_not_a_mapping(tmp_path):
    path = write(tmp_path, "scenario.yaml", "- 1\n- 2\n")
    assert_config_error(path, "<top>", "must be a mapping of Scenario fields")


def test_invalid_yaml_syntax(tmp_path):
    path = scenario_file(tmp_path, "seed: 1", "seed: [1")
    assert_config_error(path, "<top>", "not valid YAML")


# --- wrong types ------------------------------------------------------------------------------


@pytest.mark.parametrize(("old", "new", "field", "expected_type"), [
    ("variant: HAPC", "variant: HAPC\n  phi_f: abc", "controller.phi_f", "must be a number"),
    ("cycles: 32", "cycles: many", "human.behaviours[0].cycles", "must be a whole number"),
    ("cycles: 32", "cycles: 3.5", "human.behaviours[0].cycles", "must be a whole number"),
])
def test_wrong_type_names_the_field(tmp_path, old, new, field, expected_type):
    path = scenario_file(tmp_path, old, new)
    assert_config_error(path, field, expected_type)


def test_wrong_type_is_a_config_error_naming_the_file(tmp_path):
    """Holds with and without the bug above: a ConfigError naming the file and the value."""
    path = scenario_file(tmp_path, "variant: HAPC", "variant: HAPC\n  phi_f: abc")
    with pytest.raises(ConfigError) as info:
        load_scenario(str(path))
    assert Path(info.value.file) == path
    assert str(info.value).startswith(f"{path}: field '")
    assert "'abc'" in str(info.value)


# --- subject muscles --------------------------------------------------------------------------


@pytest.mark.parametrize("u_thr", ["600", "650"])
def test_threshold_not_below_saturation(tmp_path, u_thr):
    path = with_subject_file(tmp_path, "u_thr_us: 250, u_sat_us: 600",
                             f"u_thr_us: {u_thr}, u_sat_us: 600")
    assert_config_error(path, "muscles.hamstrings_r.u_sat_us",
                        f"must be > u_thr_us = {float(u_thr)}", "(got 600.0)",
                        bad_file=tmp_path / "my_subject.yaml")


@pytest.mark.parametrize("name", ["t_fat_s", "t_rec_s", "t_rise_s", "t_fall_s"])
def test_negative_time_constant(tmp_path, name):
    value = dict(zip(TABLE_I_FIELDS, TABLE_I["quadriceps_r"], strict=True))[name]
    path = with_subject_file(tmp_path, f"{name}: {value:g}", f"{name}: -{value:g}")
    assert_config_error(path, f"muscles.quadriceps_r.{name}", "must be in [0.",
                        f"(got -{value:g})",
                        bad_file=tmp_path / "my_subject.yaml")


def test_negative_delay(tmp_path):
    path = with_subject_file(tmp_path, "t_e_s: 0.06", "t_e_s: -0.01")
    assert_config_error(path, "muscles.hamstrings_r.t_e_s", "must be in [0, 1] s", "(got -0.01)",
                        bad_file=tmp_path / "my_subject.yaml")


@pytest.mark.parametrize("mu_min", ["1.0", "-0.1", "1.5"])
def test_mu_min_outside_unit_interval(tmp_path, mu_min):
    path = with_subject_file(tmp_path, "mu_min: 0.07", f"mu_min: {mu_min}")
    assert_config_error(path, "muscles.quadriceps_r.mu_min", "must be in [0, 1)",
                        f"(got {float(mu_min)})", bad_file=tmp_path / "my_subject.yaml")


def test_subject_channel_without_side(tmp_path):
    path = with_subject_file(tmp_path, "quadriceps_l:", "quadriceps:")
    assert_config_error(path, "muscles.quadriceps", "a channel name ending in _r or _l",
                        bad_file=tmp_path / "my_subject.yaml")


def test_subject_mass_out_of_range(tmp_path):
    path = with_subject_file(tmp_path, "mass_kg: 80.0", "mass_kg: 8.0")
    assert_config_error(path, "mass_kg", "must be in [20, 250] kg", "(got 8.0)",
                        bad_file=tmp_path / "my_subject.yaml")


# --- controller -------------------------------------------------------------------------------


@pytest.mark.parametrize(("name", "value"), [("phi_f", "1.0"), ("phi_e", "-0.1")])
def test_forgetting_factor_outside_unit_interval(tmp_path, name, value):
    path = scenario_file(tmp_path, "variant: HAPC", f"variant: HAPC\n  {name}: {value}")
    assert_config_error(path, f"controller.{name}", "must be in [0, 1)",
                        f"(got {float(value)})")


def test_stimulation_frequency_above_model_validity(tmp_path):
    path = scenario_file(tmp_path, "variant: HAPC", "variant: HAPC\n  stim_frequency_hz: 120")
    assert_config_error(path, "controller.stim_frequency_hz", "must be in [1, 99] Hz",
                        "(got 120.0)")


def test_unknown_variant(tmp_path):
    path = scenario_file(tmp_path, "variant: HAPC", "variant: PID")
    assert_config_error(path, "controller.variant", "one of ['HAPC', 'HPC', 'EPC', 'FPC']",
                        "(got 'PID')")


def test_unknown_exo_rate_reading(tmp_path):
    path = scenario_file(tmp_path, "variant: HAPC", "variant: HAPC\n  exo_rate: backward")
    assert_config_error(path, "controller.exo_rate", "one of ['measured', 'sampled_difference']",
                        "(got 'backward')")
    path = scenario_file(tmp_path, "variant: HAPC", "variant: HAPC\n  exo_rate: sampled_difference")
    assert load_scenario(str(path)).scenario.controller.exo_rate == "sampled_difference"
    assert ControllerConfig().exo_rate == "sampled_difference"  # the default


# --- channels ---------------------------------------------------------------------------------


def test_channel_not_in_subject_file(tmp_path):
    path = scenario_file(tmp_path, "hamstrings_l]", "gastrocnemius_l]")
    assert_config_error(path, "channels[7]", f"a muscle of the subject file: {sorted(CHANNELS)}",
                        "(got 'gastrocnemius_l')")


def test_duplicated_channel(tmp_path):
    path = scenario_file(tmp_path, "hamstrings_r,", "quadriceps_r,")
    assert_config_error(path, "channels", "must be without repeats")


# --- human behaviours -------------------------------------------------------------------------


@pytest.mark.parametrize(("count", "index"), [(1, 0), (2, 1)])
def test_behaviour_with_zero_cycles(tmp_path, count, index):
    text = SCENARIO_TEXT.replace("cycles: 32", "cycles: 0", count)
    text = text.replace("cycles: 0", "cycles: 32", count - 1)  # only behaviour `index` is 0
    path = write(tmp_path, "scenario.yaml", text)
    assert_config_error(path, f"human.behaviours[{index}].cycles", "must be in [1, 100000]",
                        "(got 0)")


def test_no_behaviours(tmp_path):
    head = SCENARIO_TEXT.split("  behaviours:")[0]
    path = write(tmp_path, "scenario.yaml", head + "  behaviours: []\n")
    assert_config_error(path, "human.behaviours", "must be a non-empty list")


def test_deviation_with_unknown_joint(tmp_path):
    path = scenario_file(tmp_path, "{joint: hip, phase: 0.90, width: 0.15, amplitude_deg: -1.5}",
                         "{joint: ankle, phase: 0.90, width: 0.15, amplitude_deg: -1.5}")
    assert_config_error(path, "human.behaviours[1].deviations[1].joint",
                        "must be one of ['hip', 'knee']", "(got 'ankle')")


def test_gain_list_with_wrong_length(tmp_path):
    path = scenario_file(tmp_path, "strength_nm: [100.0, 60.0]", "strength_nm: [100.0]")
    assert_config_error(path, "human.strength_nm", "two values: [hip, knee]",
                        "(got [100.0])")


# --- plant ------------------------------------------------------------------------------------


@pytest.mark.parametrize(("step", "shown"), [("0.003", "0.003"), ("0.004", "0.004"),
                                             ("0.006", "0.006"), ("0.00005", "5e-05")])
def test_discrete_step_not_an_integer_fraction_of_the_controller_period(tmp_path, step, shown):
    path = scenario_file(tmp_path, "time_step_s: 0.0 ", f"time_step_s: {step} ")
    assert_config_error(path, "plant.time_step_s",
                        "0 (continuous) or an integer fraction of the controller period",
                        f"(got {shown})")


def test_time_step_longer_than_the_controller_period(tmp_path):
    path = scenario_file(tmp_path, "time_step_s: 0.0 ", "time_step_s: 0.02 ")
    assert_config_error(path, "plant.time_step_s", "must be in [0, 0.01]", "(got 0.02)")


@pytest.mark.parametrize("step", ["0.0", "0.001", "0.002", "0.0025", "0.01"])
def test_time_step_zero_or_integer_fractions_are_accepted(tmp_path, step):
    loaded = load_scenario(str(scenario_file(tmp_path, "time_step_s: 0.0 ",
                                             f"time_step_s: {step} ")))
    assert loaded.scenario.plant.time_step_s == float(step)


def test_unknown_integrator(tmp_path):
    path = scenario_file(tmp_path, "integrator: runge_kutta2", "integrator: euler")
    assert_config_error(path, "plant.integrator", "runge_kutta2", "(got 'euler')")


def test_integrator_step_longer_than_the_controller_period(tmp_path):
    path = scenario_file(tmp_path, "max_step_s: 0.01", "max_step_s: 0.02")
    assert_config_error(path, "plant.max_step_s", "must be in [1e-05, 0.01]", "(got 0.02)")


# --- missing files and names ------------------------------------------------------------------


def test_missing_subject_file(tmp_path):
    path = scenario_file(tmp_path, "subject: pilot", "subject: my_subject.yaml")
    with pytest.raises(FileNotFoundError, match="subject file not found: my_subject.yaml"):
        load_scenario(str(path))


def test_unknown_bundled_subject_name(tmp_path):
    path = scenario_file(tmp_path, "subject: pilot", "subject: nobody")
    with pytest.raises(FileNotFoundError) as info:
        load_scenario(str(path))
    assert "no subject named 'nobody'" in str(info.value)
    assert "['pilot']" in str(info.value)


def test_missing_scenario_file(tmp_path):
    path = tmp_path / "absent.yaml"
    with pytest.raises(FileNotFoundError) as info:
        load_scenario(str(path))
    assert str(info.value) == f"scenario file not found: {path}"


def test_unknown_bundled_scenario_name():
    with pytest.raises(FileNotFoundError) as info:
        load_scenario("no_such_scenario")
    message = str(info.value)
    assert "no scenario named 'no_such_scenario'" in message
    bundled = sorted(p.stem for p in scenarios_dir().glob("*.yaml"))
    assert "high_low_error" in bundled
    assert str(bundled) in message


# --- true muscle overrides --------------------------------------------------------------------

TWO_CHANNELS = "channels: [quadriceps_r, hamstrings_r]\n"


def scenario_with_overrides(tmp_path: Path, overrides: str) -> Path:
    start, rest = SCENARIO_TEXT.split("channels: [", 1)
    text = start + TWO_CHANNELS + rest.split("]\n", 1)[1]
    return write(tmp_path, "scenario.yaml", text + "true_muscle_overrides:\n" + overrides)


def test_override_for_a_channel_not_in_channels(tmp_path):
    path = scenario_with_overrides(tmp_path, "  hip_flexor_l: {t_fat_s: 30.0}\n")
    assert_config_error(path, "true_muscle_overrides.hip_flexor_l",
                        "one of the scenario's channels ['quadriceps_r', 'hamstrings_r']")


def test_override_with_an_unknown_parameter(tmp_path):
    path = scenario_with_overrides(tmp_path, "  quadriceps_r: {t_fatt_s: 30.0}\n")
    err = assert_config_error(path, "true_muscle_overrides.quadriceps_r.t_fatt_s",
                              "unknown; allowed: ")
    numeric = sorted(f.name for f in dc.fields(MuscleParams) if f.type is float)
    assert str(numeric) in str(err)
    assert "'t_fat_s'" in str(err) and "'joint'" not in str(err)


def test_override_out_of_range_is_caught_at_load(tmp_path):
    path = scenario_with_overrides(tmp_path, "  quadriceps_r: {t_fat_s: -3.0}\n")
    assert_config_error(path, "true_muscle_overrides.quadriceps_r.t_fat_s", "must be in [0.1,",
                        "(got -3.0)")


def test_valid_override_changes_only_the_true_muscle(tmp_path):
    path = scenario_with_overrides(tmp_path, "  quadriceps_r: {t_fat_s: 30.0, mu_min: 0.2}\n")
    loaded = load_scenario(str(path))
    assert loaded.scenario.channels == ["quadriceps_r", "hamstrings_r"]
    estimate = loaded.subject.muscles["quadriceps_r"]
    true = loaded.true_muscle("quadriceps_r")
    assert (true.t_fat_s, true.mu_min) == (30.0, 0.2)
    assert (estimate.t_fat_s, estimate.mu_min) == (57.01, 0.07)  # the estimate is untouched
    assert dc.replace(true, t_fat_s=57.01, mu_min=0.07) == estimate
    assert loaded.true_muscle("hamstrings_r") == loaded.subject.muscles["hamstrings_r"]


# --- the bundled files ------------------------------------------------------------------------


def test_bundled_scenario_loads_by_name_and_by_path():
    by_name = load_scenario("high_low_error")
    by_path = load_scenario(str(BUNDLED_SCENARIO))
    assert by_name.scenario == by_path.scenario
    assert by_name.scenario_file == BUNDLED_SCENARIO
    assert by_name.subject_file == PILOT
    assert by_name.scenario.name == "high_low_error"
    assert by_name.total_cycles == 64
    assert [b.cycles for b in by_name.scenario.human.behaviours] == [32, 32]
    assert [b.name for b in by_name.scenario.human.behaviours] == ["high_error", "low_error"]
    assert len(by_name.scenario.channels) == 8
    assert by_name.scenario.channels == CHANNELS
    assert by_name.scenario.controller == ControllerConfig(variant="HAPC")


def test_pilot_subject_is_table_one():
    subject = load_subject(PILOT)
    assert (subject.name, subject.sex, subject.age_years) == ("pilot", "male", 30.0)
    assert subject.mass_kg == 80.0
    assert sorted(subject.muscles) == sorted(CHANNELS)
    for channel, row in TABLE_I.items():
        muscle = subject.muscles[channel]
        got = tuple(getattr(muscle, name) for name in TABLE_I_FIELDS)
        assert got == row, channel  # exact: the file holds the paper's decimals
        assert muscle.joint == "knee"
        assert muscle.direction == ("extensor" if channel.startswith("quad") else "flexor")
        assert muscle.model_muscle == ("vasti" if channel.startswith("quad") else "bifemsh")
    # the hip channels share one YAML anchor per direction: left and right are equal
    assert subject.muscles["hip_flexor_r"] == subject.muscles["hip_flexor_l"]
    assert subject.muscles["hip_extensor_r"] == subject.muscles["hip_extensor_l"]
    assert load_scenario("high_low_error").subject == subject


def test_relative_subject_is_found_beside_the_scenario(tmp_path, monkeypatch):
    folder = tmp_path / "elsewhere"
    folder.mkdir()
    path = with_subject_file(folder, "name: pilot", "name: my_pilot")
    monkeypatch.chdir(tmp_path)  # not the scenario's folder
    loaded = load_scenario(str(path))
    assert loaded.subject_file == folder / "my_subject.yaml"
    assert loaded.subject.name == "my_pilot"
    assert loaded.subject.muscles == load_subject(PILOT).muscles


def test_resolved_scenario_round_trips_through_yaml_dump_typed(tmp_path):
    loaded = load_scenario("high_low_error")
    resolved = dc.replace(loaded.scenario, subject=str(loaded.subject_file))
    dumped = write(tmp_path, "resolved.yaml", yaml_dump_typed(resolved))
    assert yaml_load_typed(schema=Scenario, filename=str(dumped)) == resolved
    again = load_scenario(str(dumped))
    assert again.scenario == resolved
    assert again.subject == loaded.subject
    # and the subject itself
    subject_file = write(tmp_path, "subject.yaml", yaml_dump_typed(loaded.subject))
    assert load_subject(subject_file) == loaded.subject
    assert isinstance(load_subject(subject_file), Subject)


# --- comparison fields ------------------------------------------------------------------------

@pytest.mark.parametrize(("variants", "field", "fragment"), [
    ("[HPC, EPC]", "variants", "includes HAPC"),
    ("[HAPC, HAPC]", "variants", "without repeats"),
    ("[HAPC, XPC]", "variants[1]", "one of ['HAPC', 'HPC', 'EPC', 'FPC']"),
])
def test_bad_variant_lists(tmp_path, variants, field, fragment):
    path = scenario_file(tmp_path, "seed: 1", f"seed: 1\nvariants: {variants}")
    assert_config_error(path, field, fragment)


def test_reported_change_keys_and_duration(tmp_path):
    path = scenario_file(tmp_path, "seed: 1", "seed: 1\nreported_changes_percent: {ankle.exo: 1}")
    assert_config_error(path, "reported_changes_percent.ankle.exo", "<joint>.<quantity>[.<leg>]")
    path = scenario_file(tmp_path, "seed: 1", "seed: 1\nduration_s: -5")
    assert_config_error(path, "duration_s", "in [0.1, 3600] s")
    loaded = load_scenario("pilot_experiment")
    assert loaded.scenario.duration_s == 600.0 and loaded.scenario.variants == ["HAPC", "HPC"]
    assert loaded.scenario.reported_changes_percent["knee.fatigue"] == -37.0


def test_every_number_in_the_files_has_a_range_and_the_docs_list_them():
    """Every numeric field is ranged, and the docs' field reference is generated from the
    same table `hapc scenarios --fields` prints (a directive of docs/_ext), so it cannot
    drift."""
    assert unranged_numbers(Scenario) == [] and unranged_numbers(Subject) == []
    page = (SOURCE_ROOT / "docs" / "reference" / "fields.md").read_text()
    assert "```{hapc-fields}\n```" in page
    extension = (SOURCE_ROOT / "docs" / "_ext" / "hapc_reference.py").read_text()
    assert "fields_table()" in extension
    table = fields_table().splitlines()
    assert table[0] == "| file | field | default | allowed |"
    assert any("`controller.phi_e`" in row for row in table)
