"""The sweep file: validation naming the file and field, case expansion (order, ids, random
draws), dotted-path edits of a scenario, and every case validated as a scenario."""

import copy
import dataclasses as dc
import itertools
from pathlib import Path

import numpy as np
import pytest

from hapc_drake.config.data_files import resolve_sweep, sweeps_dir
from hapc_drake.config.scenario import load_scenario
from hapc_drake.config.typed_yaml import ConfigError, load_typed
from hapc_drake.sweeping.spec import SweepSpec, load_sweep, resolved_spec_yaml, set_path

BASE = "scenario: high_low_error\n"


def write(folder: Path, body: str, header: str = "name: t\n" + BASE) -> Path:
    """A sweep file in `folder` with the name and base scenario, then `body`."""
    file = folder / "sweep.yaml"
    file.write_text(header + body)
    return file


@pytest.fixture(scope="module")
def base():
    """The bundled high/low-error scenario, as every sweep here starts from it."""
    return load_scenario("high_low_error").scenario


def test_grid_seeds_variants_expand_in_order_with_stable_ids(tmp_path, base):
    file = write(tmp_path, """
seeds: [3, 1]
variants: [HPC, HAPC]
grid:
  controller.phi_e: [0.9, 0.95, 0.98]
  human.behaviours[0].stiffness_scale: [0.6, 1.0]
""")
    sweep = load_sweep(str(file))
    assert sweep.file == file
    assert sweep.paths == ["controller.phi_e", "human.behaviours[0].stiffness_scale"]
    expected = list(itertools.product([0.9, 0.95, 0.98], [0.6, 1.0], [3, 1], ["HPC", "HAPC"]))
    assert len(sweep.cases) == 24
    assert [c.id for c in sweep.cases] == [f"c{i:04d}" for i in range(1, 25)]
    got = [(*c.values.values(), c.seed, c.variant) for c in sweep.cases]
    assert got == expected
    assert [c.id for c in load_sweep(str(file)).cases] == [c.id for c in sweep.cases]
    for case in sweep.cases:
        phi_e, stiffness = case.values["controller.phi_e"], case.values[sweep.paths[1]]
        b0, b1 = base.human.behaviours
        wanted = dc.replace(
            base, name=f"t-{case.id}", seed=case.seed,
            controller=dc.replace(base.controller, phi_e=phi_e, variant=case.variant),
            human=dc.replace(base.human,
                             behaviours=[dc.replace(b0, stiffness_scale=stiffness), b1]))
        assert case.loaded.scenario == wanted
        assert case.loaded.subject == sweep.base.subject
        assert case.loaded.scenario_file == sweep.base.scenario_file
        assert case.loaded.subject_file == sweep.base.subject_file
    assert sweep.base.scenario == base  # the base itself is untouched


def test_no_grid_no_draws_is_the_base_scenario_once(tmp_path, base):
    sweep = load_sweep(str(write(tmp_path, "")))
    assert sweep.paths == []
    [case] = sweep.cases
    assert (case.id, case.values, case.seed, case.variant) == ("c0001", {}, None, None)
    assert case.loaded.scenario == dc.replace(base, name="t-c0001")


def test_duration_applies_to_the_base_and_every_case(tmp_path):
    sweep = load_sweep(str(write(tmp_path, "duration_s: 20\nseeds: [1, 2]\n")))
    assert sweep.base.scenario.duration_s == 20.0
    assert [c.loaded.scenario.duration_s for c in sweep.cases] == [20.0, 20.0]
    assert [c.loaded.scenario.seed for c in sweep.cases] == [1, 2]


RANDOM = """
random:
  n: 5
  seed: {seed}
  ranges:
    controller.k0_nm_per_rad: [200, 400]
    human.behaviours[1].deviations[0].amplitude_deg: [-6.0, -2.0]
"""


def test_random_draws_are_reproducible_and_inside_their_ranges(tmp_path):
    sweep = load_sweep(str(write(tmp_path, RANDOM.format(seed=7))))
    assert sweep.paths == ["controller.k0_nm_per_rad",
                           "human.behaviours[1].deviations[0].amplitude_deg"]
    draws = np.random.default_rng(7).uniform([200, -6.0], [400, -2.0], size=(5, 2))
    assert [list(c.values.values()) for c in sweep.cases] == draws.tolist()
    for case in sweep.cases:
        k0, amplitude = case.values.values()
        assert 200 <= k0 < 400 and -6.0 <= amplitude < -2.0
        assert case.loaded.scenario.controller.k0_nm_per_rad == k0
        assert case.loaded.scenario.human.behaviours[1].deviations[0].amplitude_deg == amplitude
    again = load_sweep(str(write(tmp_path, RANDOM.format(seed=7))))
    assert [c.values for c in again.cases] == [c.values for c in sweep.cases]
    other = load_sweep(str(write(tmp_path, RANDOM.format(seed=8))))
    assert [c.values for c in other.cases] != [c.values for c in sweep.cases]


def test_every_grid_point_meets_every_draw(tmp_path):
    sweep = load_sweep(str(write(tmp_path, "grid:\n  controller.phi_f: [0.9, 0.98]\n"
                                 "variants: [HAPC, EPC]\n" + RANDOM.format(seed=1))))
    assert len(sweep.cases) == 2 * 5 * 2
    assert sweep.paths[0] == "controller.phi_f"
    draws = np.random.default_rng(1).uniform([200, -6.0], [400, -2.0], size=(5, 2)).tolist()
    expected = [(phi_f, *draw, variant) for phi_f, draw, variant
                in itertools.product([0.9, 0.98], draws, ["HAPC", "EPC"])]
    assert [(*c.values.values(), c.variant) for c in sweep.cases] == expected


def test_set_path_edits_nested_lists_and_mappings_without_mutating(base):
    before = copy.deepcopy(base)
    amplitude = set_path(base, "human.behaviours[0].deviations[1].amplitude_deg", -7.5)
    assert amplitude.human.behaviours[0].deviations[1].amplitude_deg == -7.5
    assert amplitude.human.behaviours[0].deviations[0] == base.human.behaviours[0].deviations[0]
    assert amplitude.human.behaviours[1] == base.human.behaviours[1]
    kp = set_path(base, "human.kp_nm_per_rad[1]", 80)
    assert kp.human.kp_nm_per_rad == [base.human.kp_nm_per_rad[0], 80.0]
    cycles = set_path(base, "human.behaviours[1].cycles", 40.0)
    assert type(cycles.human.behaviours[1].cycles) is int
    assert cycles.human.behaviours[1].cycles == 40
    override = set_path(base, "true_muscle_overrides.quadriceps_r.beta", 0.1)
    assert override.true_muscle_overrides == {"quadriceps_r": {"beta": 0.1}}
    both = set_path(override, "true_muscle_overrides.quadriceps_r.t_fat_s", 30)
    assert both.true_muscle_overrides == {"quadriceps_r": {"beta": 0.1, "t_fat_s": 30.0}}
    assert override.true_muscle_overrides == {"quadriceps_r": {"beta": 0.1}}
    assert set_path(base, "duration_s", 12).duration_s == 12.0
    assert set_path(base, "seed", 5).seed == 5
    assert base == before


@pytest.mark.parametrize(("path", "value", "message"), [
    ("human.behaviours[5].cycles", 1, "human.behaviours[5]: index out of range (the scenario "
     "has 2 behaviours)"),
    ("human.kp_nm_per_rad[2]", 1, "human.kp_nm_per_rad[2]: index out of range (the scenario "
     "has 2 kp_nm_per_rad)"),
    ("controller.phi_x", 1, "controller.phi_x: unknown; fields here: variant, rate_hz,"),
    ("controller.variant", 1, "controller.variant: a string ('HAPC'), not a number"),
    ("human.kp_nm_per_rad", 1, "index it: human.kp_nm_per_rad[0] to [1]"),
    ("human.behaviours[0].deviations", 1, "a list of 2 deviations"),
    ("human.behaviours.cycles", 1, "human.behaviours: a list of 2 behaviours"),
    ("controller", 1, "controller: a section (ControllerConfig: variant, rate_hz"),
    ("controller.phi_e.x", 1, "controller.phi_e: a number (0.95), so it has no .x"),
    ("reported_changes_percent.hip", 1, "a mapping (only true_muscle_overrides"),
    ("true_muscle_overrides.knee_r.beta", 1, "not a channel of the scenario; its channels: "
     "hip_flexor_r"),
    ("true_muscle_overrides.quadriceps_r.joint", 1, "unknown; a muscle's numeric parameters: "
     "u_thr_us"),
    ("true_muscle_overrides.quadriceps_r", 1, "true_muscle_overrides.<channel>.<param>"),
    ("human.behaviours[0].cycles", 2.5, "a whole-number field (got 2.5)"),
    ("controller.phi_e", float("nan"), "must be a finite number"),
    ("controller.phi_e", True, "must be a finite number"),
    ("human..cycles", 1, "not a dotted path"),
    ("human.behaviours[01].cycles", 1, "not a dotted path"),
])
def test_set_path_says_what_is_there_and_what_is_allowed(base, path, value, message):
    with pytest.raises(ValueError) as err:
        set_path(base, path, value)
    assert message in str(err.value)


def refused(folder: Path, body: str, field: str, header: str = "name: t\n" + BASE) -> str:
    """The ConfigError of loading the sweep: it names the sweep file and `field`."""
    file = write(folder, body, header)
    with pytest.raises(ConfigError) as err:
        load_sweep(str(file))
    assert (err.value.file, err.value.field) == (str(file), field), str(err.value)
    return err.value.problem


@pytest.mark.parametrize(("body", "field", "problem"), [
    ("grids: {}\n", "grids", "unknown key"),
    ("grid:\n  controller.phi_x: [1.0]\n", "grid.controller.phi_x", "unknown; fields here"),
    ("grid:\n  human.behaviours[5].cycles: [2]\n", "grid.human.behaviours[5].cycles",
     "index out of range (the scenario has 2 behaviours)"),
    ("grid:\n  controller.variant: [1]\n", "grid.controller.variant", "not a number"),
    ("grid:\n  controller.phi_e: []\n", "grid.controller.phi_e", "a non-empty list"),
    ("grid:\n  controller.phi_e: [0.9, 0.95, 0.9]\n", "grid.controller.phi_e[2]",
     "not a repeat of grid.controller.phi_e[0]"),
    ("grid:\n  human.behaviours[0].cycles: [10, 12.5]\n", "grid.human.behaviours[0].cycles[1]",
     "a whole-number field"),
    ("grid:\n  controller.phi_e: [0.9, .nan]\n", "grid.controller.phi_e[1]", "finite"),
    ("grid:\n  controller.phi_e: [0.9]\nrandom:\n  n: 2\n  ranges:\n"
     "    controller.phi_e: [0.9, 0.95]\n", "random.ranges.controller.phi_e", "also in grid"),
    ("random:\n  n: 2\n  ranges: {controller.phi_e: [0.9, 0.95, 0.97]}\n",
     "random.ranges.controller.phi_e", "[low, high] with low < high"),
    ("random:\n  n: 2\n  ranges: {controller.phi_e: [0.95, 0.9]}\n",
     "random.ranges.controller.phi_e", "[low, high] with low < high"),
    ("random:\n  n: 2\n  ranges:\n    human.behaviours[0].cycles: [10, 20]\n",
     "random.ranges.human.behaviours[0].cycles", "sweep this one with grid"),
    ("random:\n  n: 2\n  ranges: {controller.phi_q: [0.9, 0.95]}\n",
     "random.ranges.controller.phi_q", "unknown"),
    ("random:\n  n: 3\n", "random.ranges", "at least one path"),
    ("random:\n  ranges: {controller.phi_e: [0.9, 0.95]}\n", "random.n", "at least 1"),
    ("random:\n  n: 10001\n  ranges: {controller.phi_e: [0.9, 0.95]}\n", "random.n",
     "in [0, 10000]"),
    ("random:\n  seed: -1\n", "random.seed", "in [0, 2147483647]"),
    ("variants: [HAPC, XPC]\n", "variants[1]", "one of ['HAPC', 'HPC', 'EPC', 'FPC']"),
    ("variants: [HAPC, HPC, HAPC]\n", "variants[2]", "not a repeat of variants[0]"),
    ("seeds: [1, 2, 1]\n", "seeds[2]", "not a repeat of seeds[0]"),
    ("seeds: [1, -2]\n", "seeds[1]", "in [0, 2147483647]"),
    ("seeds: [1, 2.5]\n", "seeds[1]", "whole number"),
    ("seeds: [1]\ngrid:\n  seed: [4, 5]\n", "grid.seed", "also set by the sweep's `seeds`"),
    ("duration_s: 20\ngrid:\n  duration_s: [4, 5]\n", "grid.duration_s", "also set by"),
    ("duration_s: 0.01\n", "duration_s", "in [0.1, 3600] s"),
    ("duration_s: 5000\n", "duration_s", "in [0.1, 3600] s"),
    ("analysis: everything\n", "analysis", "one of ['findings', 'personalise']"),
])
def test_bad_sweeps_are_refused_naming_the_file_and_field(tmp_path, body, field, problem):
    assert problem in refused(tmp_path, body, field)


def test_name_and_scenario_are_required_and_the_scenario_must_load(tmp_path):
    assert "non-empty name" in refused(tmp_path, "", "name", header=BASE)
    assert "bundled scenario name" in refused(tmp_path, "", "scenario", header="name: t\n")
    missing = refused(tmp_path, "", "scenario", header="name: t\nscenario: no_such_one\n")
    assert "no scenario named 'no_such_one'" in missing
    bad = tmp_path / "bad.yaml"
    bad.write_text("channels: [quadriceps_r]\nhuman: {behaviours: [{cycles: 0}]}\n")
    problem = refused(tmp_path, "", "scenario", header="name: t\nscenario: bad.yaml\n")
    assert str(bad) in problem and "human.behaviours[0].cycles" in problem


def test_more_than_5000_cases_are_refused_saying_how_many(tmp_path):
    phi = ", ".join(f"{i / 200}" for i in range(100))
    k0 = ", ".join(f"{200 + i}" for i in range(30))
    problem = refused(tmp_path, f"seeds: [1, 2]\ngrid:\n  controller.phi_e: [{phi}]\n"
                      f"  controller.k0_nm_per_rad: [{k0}]\n", "<top>")
    assert "6000 cases (grid 100 × 30, seeds 2); at most 5000" in problem


def test_a_case_outside_the_scenario_range_is_refused_naming_the_case(tmp_path):
    problem = refused(tmp_path, "seeds: [4]\ngrid:\n  controller.phi_f: [0.9]\n"
                      "  controller.phi_e: [0.9, 1.2]\n", "grid.controller.phi_e[1]")
    assert problem.startswith("case c0002 (controller.phi_f = 0.9, controller.phi_e = 1.2, "
                              "seed = 4) is not a valid scenario: ")
    assert "high_low_error.yaml: field 'controller.phi_e': must be in [0, 1) (got 1.2)" in problem


def test_cross_field_and_override_and_duration_failures_name_the_case(tmp_path):
    problem = refused(tmp_path, "grid:\n  controller.r_db_deg: [2.0, 8.0]\n",
                      "grid.controller.r_db_deg[1]")
    assert "case c0002 (controller.r_db_deg = 8.0)" in problem and "r_fesb0_deg" in problem
    problem = refused(tmp_path, "random:\n  n: 4\n  ranges:\n"
                      "    true_muscle_overrides.quadriceps_r.beta: [1.5, 2.0]\n",
                      "random.ranges.true_muscle_overrides.quadriceps_r.beta")
    assert "case c0001" in problem and "true_muscle_overrides.quadriceps_r.beta" in problem
    problem = refused(tmp_path, "grid:\n  human.behaviours[0].cycles: [32, 5000]\n",
                      "grid.human.behaviours[0].cycles[1]")
    assert "case c0002" in problem and "at most 3600 s of walking" in problem
    assert load_sweep(str(write(tmp_path, "duration_s: 20\ngrid:\n"
                                "  human.behaviours[0].cycles: [32, 5000]\n"))).cases


def test_overrides_are_swept_into_each_case_true_muscle(tmp_path):
    sweep = load_sweep(str(write(tmp_path, "grid:\n"
                                 "  true_muscle_overrides.quadriceps_r.t_fat_s: [30, 90]\n")))
    assert [c.loaded.true_muscle("quadriceps_r").t_fat_s for c in sweep.cases] == [30.0, 90.0]
    assert sweep.base_value("true_muscle_overrides.quadriceps_r.t_fat_s") == \
        sweep.base.subject.muscles["quadriceps_r"].t_fat_s
    assert sweep.base_value("controller.phi_e") == 0.95


def test_a_relative_scenario_is_found_beside_the_sweep_file_first(tmp_path, monkeypatch):
    folder = tmp_path / "study"
    folder.mkdir()
    text = load_scenario("high_low_error").scenario_file.read_text()
    (folder / "mine.yaml").write_text(text.replace("name: high_low_error", "name: mine"))
    monkeypatch.chdir(tmp_path)
    sweep = load_sweep(str(write(folder, "", header="name: t\nscenario: mine.yaml\n")))
    assert sweep.base.scenario_file == folder / "mine.yaml"
    assert sweep.base.scenario.name == "mine"


def test_resolved_spec_fills_defaults_keeps_the_order_and_reads_back(tmp_path):
    file = write(tmp_path, "grid:\n  controller.phi_e: [0.9]\n  controller.phi_f: [0.9]\n"
                 "  controller.gamma0: [1.0]\n")
    sweep = load_sweep(str(file))
    text = resolved_spec_yaml(sweep)
    assert text.startswith("# 1 cases; swept paths in case order (grid, the last fastest, then "
                           "random): controller.phi_e, controller.phi_f, controller.gamma0\n")
    assert "random:\n  n: 0\n  seed: 0\n  ranges: {}\n" in text
    (tmp_path / "resolved.yaml").write_text(text)
    assert load_typed(tmp_path / "resolved.yaml", SweepSpec) == sweep.spec
    assert resolved_spec_yaml(load_sweep(str(file))) == text


def test_sweeps_are_found_by_bundled_name_or_path(tmp_path):
    assert sweeps_dir().is_dir()
    with pytest.raises(FileNotFoundError, match="no sweep named 'no_such_sweep'"):
        resolve_sweep("no_such_sweep")
    file = write(tmp_path, "")
    assert resolve_sweep(str(file)) == file


@pytest.mark.parametrize("name", sorted(p.stem for p in sweeps_dir().glob("*.yaml")))
def test_every_bundled_sweep_loads(name):
    sweep = load_sweep(name)
    assert sweep.cases and sweep.file == sweeps_dir() / f"{name}.yaml"
