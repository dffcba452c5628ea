"""The Python API for studies: `run` a scenario, `compare` its controllers, `sweep` a sweep
file. Each checks its inputs as the command line does (a bad one raises `ConfigError` with the
command's message), returns its results (summary, pandas tables, figures) and writes, on
request, exactly the folder the command writes."""

import dataclasses as dc
import numbers
import os
import sys
from collections.abc import Mapping
from functools import cached_property
from pathlib import Path
from typing import Any

from hapc_drake.config.data_files import resolve_subject
from hapc_drake.config.dotted_paths import overridden
from hapc_drake.config.limits import MAX_SIMULATED_S, Bound
from hapc_drake.config.scenario import (
    VARIANTS,
    LoadedScenario,
    load_scenario,
    validate_loaded,
)
from hapc_drake.config.subject import load_subject
from hapc_drake.config.typed_yaml import ConfigError, short
from hapc_drake.sim.run_log import RunLog

ScenarioLike = str | os.PathLike | LoadedScenario
Overrides = Mapping[str, float] | None
DURATION = Bound(0.1, MAX_SIMULATED_S, "s")  # as `hapc simulate --duration`


def load(scenario: ScenarioLike, *, subject: str | os.PathLike | None = None,
         overrides: Overrides = None, variant: str | None = None) -> LoadedScenario:
    """A checked scenario: a bundled name, a path, or a LoadedScenario (checked again, so one
    made with `dataclasses.replace` gets the files' checks); `subject` replaces its subject,
    `overrides` set numeric fields by dotted path as sweep files do (`hapc simulate --set`),
    `variant` its controller (named <scenario>_<variant>, as `hapc compare` names it)."""
    if isinstance(scenario, LoadedScenario):
        loaded = scenario
        if subject is not None:
            file = resolve_subject(str(subject))
            loaded = dc.replace(loaded, subject=load_subject(file), subject_file=file)
        validate_loaded(loaded)
    else:
        loaded = load_scenario(str(scenario), None if subject is None else str(subject))
    loaded = overridden(loaded, dict(overrides or {}))
    if variant is None:
        return loaded
    from hapc_drake.comparison.runner import variant_scenario

    if variant not in VARIANTS:
        raise ConfigError(loaded.scenario_file, "controller.variant (override)",
                          f"one of {list(VARIANTS)} (got {short(variant)})")
    return variant_scenario(loaded, variant)


def _progress(show: bool):
    """The command line's progress bar on stderr, or None."""
    if not show:
        return None
    from hapc_drake.cli.common import progress_bar

    return progress_bar(sys.stderr)


def _claim(folder: str | os.PathLike, force: bool, command: str) -> Path:
    """`folder` claimed for writing as the commands claim --out (new or empty; `force` moves
    a full one aside)."""
    from hapc_drake.cli.common import claim_out

    return claim_out(Path(folder), Path(folder).name, force, command)


@dc.dataclass(frozen=True)
class Run:
    """One simulated run: its scenario, logs and what `hapc simulate` makes of them."""

    loaded: LoadedScenario
    log: RunLog

    @cached_property
    def _ticks(self):
        from hapc_drake.results.tables import align

        return align(self.log, len(self.loaded.scenario.channels))

    @cached_property
    def summary(self) -> dict:
        """The run's metrics: summary.json's contents."""
        import json

        from hapc_drake.results.tables import summary

        return json.loads(json.dumps(summary(self._ticks, self.loaded, self.log.wall_s)))

    @cached_property
    def ticks(self):
        """ticks.csv as a pandas DataFrame (one row per controller tick; its columns and units)."""
        import pandas as pd

        from hapc_drake.results.tables import tick_table

        header, columns = tick_table(self._ticks, self.loaded.scenario.channels)
        return pd.DataFrame(dict(zip(header, columns, strict=True)))

    @cached_property
    def cycles(self):
        """cycles.csv as a pandas DataFrame (one row per leg and gait cycle)."""
        import pandas as pd

        from hapc_drake.results.tables import cycle_rows

        header, rows = cycle_rows(self._ticks, self.loaded.scenario.channels)
        return pd.DataFrame(rows, columns=header)

    def figure(self, name: str):
        """One figure of the results folder (e.g. "path.png") as a matplotlib Figure."""
        from hapc_drake.results.plots import run_figure

        return run_figure(name, self._ticks, self.loaded)

    def write(self, folder: str | os.PathLike, *, animation: bool = True,
              force: bool = False) -> Path:
        """Write the folder `hapc simulate` writes (new or empty; `force` moves a full one
        aside); returns it."""
        from hapc_drake.cli.common import mark_complete
        from hapc_drake.run_folder import write_run_folder

        out = _claim(folder, force, "hapc_drake.run(...).write")
        write_run_folder(out, self.loaded, self.log, animation)
        mark_complete(out)
        return out


def _check_duration(loaded: LoadedScenario, duration_s: float | None) -> None:
    """`duration_s` within what `hapc simulate --duration` allows, and the run's length."""
    number = isinstance(duration_s, numbers.Real) and not isinstance(duration_s, bool)
    if duration_s is not None and not (number and DURATION.allows(duration_s)):
        raise ConfigError(loaded.scenario_file, "duration_s (argument)",
                          f"must be a finite number {DURATION.text()} (got {short(duration_s)})")
    loaded.check_simulated_duration(duration_s)


def run(scenario: ScenarioLike, *, subject: str | os.PathLike | None = None,
        overrides: Overrides = None, duration_s: float | None = None,
        variant: str | None = None, progress: bool = False) -> Run:
    """Simulate a scenario (see `load` for the arguments) for `duration_s` (as `hapc simulate
    --duration`; default: the scenario's) and return the Run; `progress` draws the command
    line's progress bar on stderr."""
    from hapc_drake.sim.simulate import simulate

    loaded = load(scenario, subject=subject, overrides=overrides, variant=variant)
    _check_duration(loaded, duration_s)
    return Run(loaded, simulate(loaded, duration_s, on_progress=_progress(progress)))


@dc.dataclass(frozen=True)
class Comparison:
    """The variants of one scenario run on the same subject and behaviour, and their table."""

    loaded: LoadedScenario
    runs: dict[str, Run]

    @cached_property
    def _tables(self) -> tuple[list[dict], list[dict] | None]:
        from hapc_drake.comparison.outcome import comparison_tables

        return comparison_tables(self.loaded, {v: r.summary for v, r in self.runs.items()})

    @cached_property
    def table(self):
        """comparison.csv as a DataFrame: a row per variant, its metrics and their ratios to
        HAPC's."""
        import pandas as pd

        return pd.DataFrame(self._tables[0])

    @cached_property
    def changes(self):
        """The HPC → HAPC changes (%) beside the paper's, as a DataFrame; None without HPC."""
        import pandas as pd

        changes = self._tables[1]
        return None if changes is None else pd.DataFrame(changes)

    def figure(self):
        """comparison.png as a matplotlib Figure."""
        from hapc_drake.comparison.outcome import comparison_title
        from hapc_drake.comparison.plots import comparison_figure

        return comparison_figure(self._tables[0], comparison_title(self.loaded))

    def write(self, folder: str | os.PathLike, *, animation: bool = True,
              force: bool = False) -> Path:
        """Write the folder `hapc compare` writes (a folder per variant, the comparison files);
        returns it."""
        from hapc_drake.cli.common import mark_complete
        from hapc_drake.comparison.outcome import write_comparison_files
        from hapc_drake.comparison.runner import write_variant_folder

        out = _claim(folder, force, "hapc_drake.compare(...).write")
        for variant, r in self.runs.items():
            write_variant_folder(out / variant, variant, r.loaded, r.log, animation)
        write_comparison_files(out, self.loaded, *self._tables)
        mark_complete(out)
        return out


def compare(scenario: ScenarioLike, *, subject: str | os.PathLike | None = None,
            overrides: Overrides = None, duration_s: float | None = None,
            variants: list[str] | None = None, progress: bool = False) -> Comparison:
    """Run the scenario's `variants` (or these) one after the other in this process and return
    the Comparison (`hapc compare` runs them in parallel processes)."""
    loaded = load(scenario, subject=subject, overrides=overrides)
    _check_duration(loaded, duration_s)
    names = list(variants if variants is not None else loaded.scenario.variants)
    if not names or "HAPC" not in names:
        raise ConfigError(loaded.scenario_file, "variants", "must list the controllers to "
                          "compare, HAPC among them (the reference), e.g. [HAPC, HPC, EPC, FPC]")
    runs = {v: run(loaded, variant=v, duration_s=duration_s, progress=progress) for v in names}
    return Comparison(loaded, runs)


@dc.dataclass(frozen=True)
class Sweep:
    """A sweep's cases, run: each case's summary (None if it failed) or error, and its tables."""

    sweep: Any  # hapc_drake.sweeping.spec.LoadedSweep
    summaries: dict[str, dict | None]
    errors: dict[str, str]

    @cached_property
    def rows(self) -> list[dict]:
        """The cases' rows as cases.csv holds them (values, seed, variant, metrics, status)."""
        from hapc_drake.sweeping.command import case_row
        from hapc_drake.sweeping.tables import metric_values

        return [case_row(c, metric_values(self.summaries[c.id]))
                if self.summaries.get(c.id) is not None else case_row(c, error=self.errors[c.id])
                for c in self.sweep.cases]

    @cached_property
    def cases(self):
        """cases.csv as a DataFrame: a row per case, its swept values, seed, variant, metrics,
        status and error."""
        import pandas as pd

        from hapc_drake.sweeping.tables import cases_table

        header, lines = cases_table(self.sweep.paths, self.rows)
        return pd.DataFrame(lines, columns=header)

    def write(self, folder: str | os.PathLike, *, force: bool = False) -> Path:
        """Write the folder `hapc sweep` writes (sweep.yaml, cases/<case>/, cases.csv, the
        figures and the analysis); returns it."""
        from hapc_drake.cli.common import mark_complete
        from hapc_drake.results.tables import write_inputs
        from hapc_drake.sweeping.command import record_case, write_sweep_tables
        from hapc_drake.sweeping.runner import CaseResult
        from hapc_drake.sweeping.spec import resolved_spec_yaml

        out = _claim(folder, force, "hapc_drake.sweep(...).write")
        (out / "sweep.yaml").write_text(resolved_spec_yaml(self.sweep), encoding="utf-8")
        for case in self.sweep.cases:
            case_dir = out / "cases" / case.id
            case_dir.mkdir(parents=True)
            write_inputs(case_dir, case.loaded, "hapc simulate")
            record_case(case_dir, CaseResult(case.id, self.summaries.get(case.id),
                                             self.errors.get(case.id, "")))
        write_sweep_tables(out, self.sweep, self.rows, say=lambda _: None)
        mark_complete(out)
        return out


def sweep(spec: str | os.PathLike, *, workers: int | None = None,
          scheduler: str | None = None, progress: bool = False) -> Sweep:
    """Check a sweep file (a bundled name or a path) and every case, run the cases on Dask (a
    LocalCluster of `workers` processes, or the scheduler at `scheduler`) and return the
    Sweep."""
    from hapc_drake.sweeping.command import SweepProgress
    from hapc_drake.sweeping.runner import connect, run_cases, scheduler_address
    from hapc_drake.sweeping.spec import load_sweep

    loaded = load_sweep(str(spec))
    address = None if scheduler is None else scheduler_address(scheduler)
    cluster = connect(address, workers)
    summaries: dict[str, dict | None] = {}
    errors: dict[str, str] = {}
    shown = SweepProgress(len(loaded.cases), quiet=not progress)

    def record(result) -> None:
        summaries[result.case] = result.summary
        if result.summary is None:
            errors[result.case] = result.error
        shown.update(result.summary is not None)

    try:
        run_cases(cluster, [(c.id, c.loaded, None) for c in loaded.cases], record, False)
    finally:
        cluster.close()
    return Sweep(loaded, summaries, errors)
