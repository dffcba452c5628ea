"""The sweep file: a base scenario, a full-factorial grid and seeded random draws over dotted
scenario paths, seeds and variants; expanded into cases, each resolved and validated as a
scenario before anything is submitted, with errors that name the sweep file and the field."""

import dataclasses as dc
import itertools
import math
from pathlib import Path

import numpy as np
from pydrake.common.yaml import yaml_dump_typed

from hapc_drake.config.data_files import resolve_sweep
from hapc_drake.config.dotted_paths import OVERRIDES, as_number, inspect_path, set_path
from hapc_drake.config.limits import MAX_SIMULATED_S
from hapc_drake.config.scenario import (
    VARIANTS,
    LoadedScenario,
    Scenario,
    load_scenario,
    validate_loaded,
)
from hapc_drake.config.typed_yaml import (
    Checker,
    ConfigError,
    check_ranges,
    load_typed,
    ranged,
)

MAX_CASES = 5000  # one sweep's cases are all resolved (and held) before any is submitted
SEED_MAX = 2**31 - 1
ANALYSES = ("findings", "personalise")  # what `hapc sweep` reports beyond the tables
# Scenario fields the sweep sets itself when given: a path may not set them a second way.
SET_BY_SPEC = {"seed": "seeds", "duration_s": "duration_s"}


@dc.dataclass
class SweepRandom:
    """`n` draws from numpy's generator seeded with `seed`, uniform in [low, high) per path."""

    n: int = ranged(0, 0, 10_000, "draws")
    seed: int = ranged(0, 0, SEED_MAX)
    ranges: dict[str, list[float]] = dc.field(default_factory=dict)


@dc.dataclass
class SweepSpec:
    """A sweep file: the base scenario (a bundled name, or a path tried beside the sweep file
    first), an optional duration, and what varies from case to case."""

    name: str = ""
    description: str = ""
    scenario: str = ""
    analysis: str = ""
    duration_s: float | None = ranged(None, 0.1, MAX_SIMULATED_S, "s")
    seeds: list[int] = ranged([], 0, SEED_MAX)
    variants: list[str] = dc.field(default_factory=list)
    grid: dict[str, list[float]] = dc.field(default_factory=dict)
    random: SweepRandom = dc.field(default_factory=SweepRandom)


@dc.dataclass(frozen=True)
class Case:
    """One resolved case: its swept values (grid paths, then random paths), seed, variant."""

    id: str
    values: dict[str, float]
    seed: int | None
    variant: str | None
    loaded: LoadedScenario


@dc.dataclass(frozen=True)
class LoadedSweep:
    """A validated sweep: its spec and file, the base scenario (the sweep's duration applied),
    the swept paths (grid, then random) and every case, in order."""

    spec: SweepSpec
    file: Path
    base: LoadedScenario
    paths: list[str]
    cases: list[Case]

    def base_value(self, path: str) -> float | None:
        """The base scenario's value at `path` (an override absent from it: the subject's
        muscle parameter), to find the default setting among the cases."""
        current = inspect_path(self.base.scenario, path)[1]
        if current is None and path.startswith(f"{OVERRIDES}."):
            channel, param = path.split(".")[1:]
            return getattr(self.base.true_muscle(channel), param)
        return current


def load_sweep(name_or_path: str) -> LoadedSweep:
    """Resolve, read and validate a sweep, and expand and validate every case, before anything
    runs; ConfigError names the sweep file and its field."""
    file = resolve_sweep(name_or_path)
    spec = load_typed(file, SweepSpec)
    check = Checker(file)
    check_ranges(spec, check)
    check.require(bool(spec.name), "name", "a non-empty name (each case's scenario is named "
                  "<name>-<case>)")
    check.require(spec.analysis in ("", *ANALYSES), "analysis",
                  f"one of {list(ANALYSES)}, or left out", spec.analysis)
    for i, variant in enumerate(spec.variants):
        check.require(variant in VARIANTS, f"variants[{i}]", f"one of {list(VARIANTS)}", variant)
    _check_case_count(spec, file)  # before any per-case (or per-value) work
    _no_repeats(check, "seeds", spec.seeds)
    _no_repeats(check, "variants", spec.variants)
    base = _load_base(spec, file)
    grid = {path: _grid_values(spec, base.scenario, path, file) for path in spec.grid}
    _check_random(spec, base.scenario, file)
    cases = _expand(spec, file, base, grid)
    return LoadedSweep(spec, file, base, [*spec.grid, *spec.random.ranges], cases)


def _check_case_count(spec: SweepSpec, file: Path) -> None:
    """At most MAX_CASES cases, counted from the spec's list lengths alone."""
    grid = spec.grid.values()
    count = (math.prod(len(v) for v in grid) * max(spec.random.n, 1)
             * max(len(spec.seeds), 1) * max(len(spec.variants), 1))
    if count > MAX_CASES:
        sizes = [f"grid {' × '.join(str(len(v)) for v in grid)}" if grid else "",
                 f"random.n {spec.random.n}" if spec.random.n else "",
                 f"seeds {len(spec.seeds)}" if spec.seeds else "",
                 f"variants {len(spec.variants)}" if spec.variants else ""]
        raise ConfigError(file, "<top>", f"{count} cases ({', '.join(s for s in sizes if s)}); "
                          f"at most {MAX_CASES} in one sweep: thin the grid or split the sweep")


def _no_repeats(check: Checker, field: str, values: list) -> None:
    """Each item of a list different from those before it (a repeat would repeat cases);
    linear in the list."""
    first: dict = {}
    for i, value in enumerate(values):
        try:
            earlier = first.setdefault(value, i)
        except TypeError:  # an unhashable item: the typed load refuses it elsewhere
            continue
        check.require(earlier == i, f"{field}[{i}]", f"not a repeat of {field}[{earlier}]",
                      value)


def _load_base(spec: SweepSpec, file: Path) -> LoadedScenario:
    """The base scenario (a path tried beside the sweep file first), the sweep's duration
    applied; its errors are the sweep's `scenario` field's."""
    Checker(file).require(bool(spec.scenario), "scenario",
                          "a bundled scenario name or a path to a scenario file")
    given = Path(spec.scenario)
    beside = file.parent / given
    where = str(beside) if not given.is_absolute() and beside.is_file() else spec.scenario
    try:
        base = load_scenario(where)
    except (ConfigError, FileNotFoundError) as err:
        raise ConfigError(file, "scenario", str(err)) from err
    if spec.duration_s is None:
        return base
    return dc.replace(base, scenario=dc.replace(base.scenario, duration_s=spec.duration_s))


def _check_path(spec: SweepSpec, base: Scenario, path: str, field: str, file: Path) -> type:
    """The kind (int or float) of the swept field at `path`, which the spec sets no other way."""
    try:
        kind = inspect_path(base, path)[0]
    except ValueError as err:
        raise ConfigError(file, field, str(err)) from err
    given = SET_BY_SPEC.get(path)
    if given is not None and getattr(spec, given) not in (None, []):
        raise ConfigError(file, field, f"also set by the sweep's `{given}`: set it one way")
    return kind


def _grid_values(spec: SweepSpec, base: Scenario, path: str, file: Path) -> list[float]:
    """A grid path's values as its field's kind: at least one, whole for an int field, no
    repeats."""
    field = f"grid.{path}"
    kind = _check_path(spec, base, path, field, file)
    values = spec.grid[path]
    Checker(file).require(bool(values), field, "a non-empty list of values")
    converted = []
    for i, value in enumerate(values):
        try:
            converted.append(as_number(kind, value, path))
        except ValueError as err:
            raise ConfigError(file, f"{field}[{i}]", str(err)) from err
    _no_repeats(Checker(file), field, converted)
    return converted


def _check_random(spec: SweepSpec, base: Scenario, file: Path) -> None:
    """Random ranges on float fields not in the grid, each [low, high] with low < high, and
    draws to make exactly when there are ranges to draw in."""
    r, check = spec.random, Checker(file)
    check.require(r.n == 0 or bool(r.ranges), "random.ranges",
                  f"at least one path to draw when random.n is {r.n}")
    check.require(r.n > 0 or not r.ranges, "random.n",
                  "at least 1 when random.ranges is given", r.n)
    for path, bounds in r.ranges.items():
        field = f"random.ranges.{path}"
        if path in spec.grid:
            raise ConfigError(file, field, f"also in grid (grid.{path}): sweep a path one way")
        kind = _check_path(spec, base, path, field, file)
        check.require(kind is float, field, "a path to a float field (random draws are not "
                      "whole numbers: sweep this one with grid)")
        check.require(len(bounds) == 2 and bounds[0] < bounds[1], field,
                      "[low, high] with low < high", bounds)


def _draws(r: SweepRandom) -> list[list[float]]:
    """The random draws, one list per draw (a value per path in spec order); [[]] if none."""
    if r.n == 0:
        return [[]]
    lows, highs = zip(*r.ranges.values(), strict=True)
    return np.random.default_rng(r.seed).uniform(lows, highs, size=(r.n, len(lows))).tolist()


def _expand(spec: SweepSpec, file: Path, base: LoadedScenario,
            grid: dict[str, list[float]]) -> list[Case]:
    """Every case: the grid's full factorial (the last path fastest) × the random draws ×
    seeds × variants (the fastest), each resolved and validated."""
    cases = []
    points = itertools.product(
        itertools.product(*(list(enumerate(v)) for v in grid.values())),
        list(enumerate(_draws(spec.random))),
        list(enumerate(spec.seeds)) or [(None, None)],
        list(enumerate(spec.variants)) or [(None, None)])
    for number, (point, (_, draw), (i_seed, seed), (i_variant, variant)) in enumerate(points, 1):
        values = dict(zip(grid, (v for _, v in point), strict=True))
        values.update(zip(spec.random.ranges, draw, strict=True))
        origins = {path: f"grid.{path}[{i}]" for path, (i, _) in zip(grid, point, strict=True)}
        origins.update({path: f"random.ranges.{path}" for path in spec.random.ranges})
        if seed is not None:
            origins["seed"] = f"seeds[{i_seed}]"
        if variant is not None:
            origins["controller.variant"] = f"variants[{i_variant}]"
        case = Case(f"c{number:04d}", values, seed, variant,
                    _case_scenario(spec, base, f"c{number:04d}", values, seed, variant))
        _validate_case(case, file, origins)
        cases.append(case)
    return cases


def _case_scenario(spec: SweepSpec, base: LoadedScenario, case_id: str,
                   values: dict[str, float], seed: int | None,
                   variant: str | None) -> LoadedScenario:
    """The base scenario with the case's values, seed and variant, named <sweep>-<case>."""
    scenario = base.scenario
    for path, value in values.items():
        scenario = set_path(scenario, path, value)
    if seed is not None:
        scenario = dc.replace(scenario, seed=seed)
    if variant is not None:
        scenario = dc.replace(scenario, controller=dc.replace(scenario.controller,
                                                              variant=variant))
    scenario = dc.replace(scenario, name=f"{spec.name}-{case_id}")
    return dc.replace(base, scenario=scenario)


def _validate_case(case: Case, file: Path, origins: dict[str, str]) -> None:
    """The case's scenario checked as `load_scenario` and a simulation check it; a failure is
    the sweep field that set the failing scenario field (else the case's first)."""
    loaded = case.loaded
    try:
        validate_loaded(loaded)
        loaded.check_simulated_duration()
    except ConfigError as err:
        field = origins.get(err.field, next(iter(origins.values()), "scenario"))
        shown = [f"{path} = {value}" for path, value in case.values.items()]
        shown += [f"seed = {case.seed}"] if case.seed is not None else []
        shown += [f"variant = {case.variant}"] if case.variant is not None else []
        what = ", ".join(shown) or "the base scenario"
        raise ConfigError(file, field, f"case {case.id} ({what}) is not a valid scenario: "
                          f"{err}") from err


def resolved_spec_yaml(sweep: LoadedSweep) -> str:
    """The spec with every default filled in (DIR/sweep.yaml, which a resumed run compares);
    pydrake sorts mapping keys, so a first line keeps the paths' order, which sets the ids."""
    order = ", ".join(sweep.paths) or "none"
    return (f"# {len(sweep.cases)} cases; swept paths in case order (grid, the last fastest, "
            f"then random): {order}\n" + yaml_dump_typed(sweep.spec))
