"""Run every controller variant a scenario lists on the same subject and behaviour (same seed),
each in its own worker process: Drake diagrams do not pickle, so each worker builds its own
from the scenario file, simulates it and writes the usual results folder."""

import dataclasses
import multiprocessing
import os
import queue
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor, wait
from pathlib import Path

from hapc_drake.config.scenario import LoadedScenario, load_scenario

SIMULATION_SHARE = 0.9  # of a variant's progress; writing its tables and figures is the rest


def variant_scenario(loaded: LoadedScenario, variant: str) -> LoadedScenario:
    """The same scenario with another controller variant."""
    scenario = loaded.scenario
    controller = dataclasses.replace(scenario.controller, variant=variant)
    return dataclasses.replace(loaded, scenario=dataclasses.replace(
        scenario, controller=controller, name=f"{scenario.name}_{variant}"))


def run_variant(scenario: str, variant: str, out: Path, progress=None,
                subject: str | None = None) -> dict:
    """Simulate one variant and write its results folder; returns its summary. `progress`,
    when given, is a queue receiving (variant, fraction done); `subject` replaces the
    scenario's."""
    from hapc_drake.results.plots import write_figures  # deferred: workers import what they use
    from hapc_drake.results.tables import align, write_results
    from hapc_drake.sim.simulate import simulate

    loaded = variant_scenario(load_scenario(scenario, subject), variant)

    def report(fraction: float, _elapsed: float = 0.0) -> None:
        if progress is not None:
            progress.put((variant, fraction))

    log = simulate(loaded, on_progress=lambda f, e: report(SIMULATION_SHARE * f))
    out.mkdir(parents=True, exist_ok=False)
    summary = write_results(out, loaded, log)
    write_figures(out, align(log, len(loaded.scenario.channels)), loaded)
    report(1.0)
    return summary


def run_variants(scenario: str, variants: list[str], out: Path, jobs: int | None = None,
                 on_progress: Callable[[dict[str, float]], None] | None = None,
                 subject: str | None = None) -> dict[str, dict]:
    """Run `variants` of `scenario` in up to `jobs` worker processes (default: one per core)
    into out/<variant>/ (`subject` replacing the scenario's); returns the summaries by
    variant (in the order given)."""
    jobs = max(1, min(jobs or os.cpu_count() or 1, len(variants)))
    context = multiprocessing.get_context("spawn")  # fresh interpreters: nothing inherited
    with context.Manager() as manager, ProcessPoolExecutor(jobs, mp_context=context) as pool:
        updates = manager.Queue()
        futures = {v: pool.submit(run_variant, scenario, v, out / v, updates, subject)
                   for v in variants}
        done = {v: 0.0 for v in variants}
        pending = set(futures.values())
        while pending:
            _, pending = wait(pending, timeout=0.25)
            while True:
                try:
                    variant, fraction = updates.get_nowait()
                except queue.Empty:
                    break
                done[variant] = fraction
            if on_progress is not None:
                on_progress(done)
        return {v: f.result() for v, f in futures.items()}

