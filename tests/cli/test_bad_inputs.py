"""A battery of bad inputs through the `hapc` command as a user runs it (a subprocess): each is
refused before anything runs, with exit code 2 and one `hapc: error:` line naming the file
and the field, no traceback, and nothing written or changed (issue 14)."""


import pytest

from hapc_drake.config.data_files import SOURCE_ROOT
from tests.helpers import SCENARIO, assert_refused, hapc

SUBJECT = (SOURCE_ROOT / "models" / "subjects" / "pilot.yaml").read_text()


def edited(text: str, old: str, new: str) -> str:
    assert old in text, old
    return text.replace(old, new, 1)


# (case, scenario text or None, subject text or None, the words the error must contain)
SCENARIO_CASES = [
    ("nan_dead_band", edited(SCENARIO, "variant: HAPC", "variant: HAPC\n  r_db_deg: .nan"),
     None, ["controller.r_db_deg", "finite"]),
    ("inf_dead_band", edited(SCENARIO, "variant: HAPC", "variant: HAPC\n  r_db_deg: .inf"),
     None, ["controller.r_db_deg"]),
    ("nan_second_of_a_pair", edited(SCENARIO, "strength_nm: [100.0, 60.0]",
                                    "strength_nm: [100.0, .nan]"),
     None, ["human.strength_nm[1]", "finite"]),
    ("infinite_strength", edited(SCENARIO, "strength_nm: [100.0, 60.0]",
                                 "strength_nm: [.inf, 60.0]"), None, ["human.strength_nm[0]"]),
    ("infinite_damping", edited(SCENARIO, "kd_nm_s_per_rad: [20.0, 10.0]",
                                "kd_nm_s_per_rad: [20.0, 1e300]"),
     None, ["human.kd_nm_s_per_rad[1]", "200"]),
    ("period_of_a_microsecond", edited(SCENARIO, "cycle_period_s: 1.1", "cycle_period_s: 0.000001"),
     None, ["human.cycle_period_s", "[0.6, 3]"]),
    ("infinite_period", edited(SCENARIO, "cycle_period_s: 1.1", "cycle_period_s: .inf"),
     None, ["human.cycle_period_s"]),
    ("negative_seed", edited(SCENARIO, "seed: 1", "seed: -3"), None, ["seed"]),
    ("empty_channel_list", SCENARIO.replace(
        SCENARIO[SCENARIO.index("channels:"):SCENARIO.index("controller:")], "channels: []\n"),
     None, ["channels", "non-empty"]),
    ("channels_as_a_string", SCENARIO.replace(
        SCENARIO[SCENARIO.index("channels:"):SCENARIO.index("controller:")],
        "channels: quadriceps_r\n"), None, ["channels", "must be a list"]),
    ("behaviours_as_a_mapping", edited(SCENARIO, "  behaviours:\n", "  behaviours: {joint: knee}\n"
                                       "  unused_behaviours:\n"), None, ["human"]),
    ("controller_as_a_list", edited(SCENARIO, "controller:\n  variant: HAPC",
                                    "controller: [1, 2]\nunused:\n  variant: HAPC"),
     None, ["controller", "must be a mapping"]),
    ("duplicate_key", edited(SCENARIO, "seed: 1", "seed: 1\nseed: 2"), None,
     ["duplicate key 'seed'"]),
    ("step_of_10_ns", edited(SCENARIO, "time_step_s: 0.0 ", "time_step_s: 0.00000001 "),
     None, ["plant.time_step_s"]),
    ("duration_that_exhausts_memory", edited(SCENARIO, "seed: 1", "seed: 1\nduration_s: 1.0e+9"),
     None, ["duration_s", "3600"]),
    ("endless_walk", edited(SCENARIO, "cycles: 32", "cycles: 90000"), None,
     ["human.behaviours", "3600"]),
    ("fesb_band_inside_dead_band", edited(SCENARIO, "variant: HAPC",
                                          "variant: HAPC\n  r_fesb0_deg: 1.0"),
     None, ["controller.r_fesb0_deg", "r_db_deg"]),
    ("nan_true_muscle", SCENARIO + "true_muscle_overrides:\n  quadriceps_r: {t_fat_s: .nan}\n",
     None, ["true_muscle_overrides.quadriceps_r.t_fat_s"]),
    ("pulse_cap_above_the_ceiling", edited(SCENARIO, "subject: pilot", "subject: subject.yaml"),
     SUBJECT.replace("pw_cap_us: 800}", "pw_cap_us: 16000}", 1).replace(
         "u_sat_us: 700,", "u_sat_us: 15000,", 1),
     ["subject.yaml", "muscles.quadriceps_r.u_sat_us", "ceiling"]),
    ("negative_age", edited(SCENARIO, "subject: pilot", "subject: subject.yaml"),
     SUBJECT.replace("age_years: 30", "age_years: -4"), ["subject.yaml", "age_years"]),
]


@pytest.mark.parametrize(("case", "scenario", "subject", "words"), SCENARIO_CASES,
                         ids=[c[0] for c in SCENARIO_CASES])
def test_a_bad_file_is_refused_before_anything_runs(tmp_path, case, scenario, subject, words):
    (tmp_path / "s.yaml").write_text(scenario)
    if subject is not None:
        (tmp_path / "subject.yaml").write_text(subject)
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    for command in (["simulate", "s.yaml", "--out", "out"], ["compare", "s.yaml", "--out", "out"]):
        result = hapc(*command, cwd=tmp_path)
        assert_refused(result, ["s.yaml" if subject is None else "subject.yaml", *words])
        assert not (tmp_path / "out").exists()  # nothing written
        assert {p.name: p.read_bytes() for p in tmp_path.iterdir()} == before  # nor changed


FLAG_CASES = [
    (["simulate", "high_low_error", "--duration", "nan"], ["--duration", "finite"]),
    (["simulate", "high_low_error", "--duration", "1e-9"], ["--duration", "0.1"]),
    (["rig", "rig_emulated", "--duration", "inf"], ["--duration"]),
    (["protocol", "identify", "--rate-hz", "inf", "--out", "p.csv"], ["--rate-hz"]),
    (["protocol", "identify", "--saturation-us", "16000", "--out", "p.csv"],
     ["--saturation-us", "ceiling"]),
    (["identify", "--synthetic", "--muscle", "quadriceps_r", "--f-max-n", "inf", "r.csv"],
     ["--f-max-n"]),
    (["identify", "--synthetic", "--muscle", "quadriceps_r", "--noise-n", "-1", "r.csv"],
     ["--noise-n"]),
    (["identify", "--synthetic", "--muscle", "quadriceps_r", "--seed", "-1", "r.csv"],
     ["--seed"]),
    (["identify", "r.csv", "--muscle", "quadriceps_r", "--beta", "nan"], ["--beta"]),
    (["identify", "r.csv", "--muscle", "quadriceps_r", "--starts", "0"], ["--starts"]),
]


@pytest.mark.parametrize(("args", "words"), FLAG_CASES, ids=[" ".join(c[0]) for c in FLAG_CASES])
def test_a_bad_flag_is_refused_in_one_line(tmp_path, args, words):
    result = hapc(*args, cwd=tmp_path)
    assert_refused(result, words)
    assert list(tmp_path.iterdir()) == []  # nothing written


def test_folders_and_unreadable_files_are_named(tmp_path):
    (tmp_path / "folder.yaml").mkdir()
    assert_refused(hapc("simulate", "folder.yaml", cwd=tmp_path), ["folder.yaml", "folder"])
    (tmp_path / "latin1.yaml").write_bytes("name: caf\xe9\n".encode("latin-1"))
    assert_refused(hapc("simulate", "latin1.yaml", cwd=tmp_path), ["latin1.yaml", "UTF-8"])


def test_a_diverged_simulation_is_named_not_written():
    """The check `simulate` runs on the joints every 1 % of a run."""
    import numpy as np

    from hapc_drake.sim.errors import SimulationDivergedError
    from hapc_drake.sim.simulate import check_joints

    check_joints(np.deg2rad([40.0, -70.0, 100.0, 179.0]), 3.0, "s.yaml")  # wild but physical
    with pytest.raises(SimulationDivergedError, match=r"t = 12.50 s \(right_knee at 158721°\)"):
        check_joints(np.deg2rad([10.0, 158721.0, 0.0, 0.0]), 12.5, "s.yaml")
    with pytest.raises(SimulationDivergedError, match="left_hip at nan°"):
        check_joints(np.array([0.0, 0.0, np.nan, 0.0]), 1.0, "s.yaml")
