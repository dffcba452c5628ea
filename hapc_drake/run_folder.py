"""A simulation's results folder from its logs: the tables, summary, OpenSim files, inputs,
figures and (optionally) animation.html — the one writer `hapc simulate`, `hapc compare`'s
variants, `hapc sweep --keep-results` and the Python API's `Run.write` share. A room of its own
above results and animation (it draws on both, as hapc_drake.station draws on sim and rig),
below the concerns that write run folders."""

from dataclasses import dataclass
from pathlib import Path

from hapc_drake.config.scenario import LoadedScenario
from hapc_drake.sim.run_log import RunLog


@dataclass(frozen=True)
class WrittenRun:
    """What `write_run_folder` wrote: the summary, the figure and animation files, and the
    seconds the animation took (0 without one)."""

    summary: dict
    files: list[Path]
    animation_s: float


def write_run_folder(out: Path, loaded: LoadedScenario, log: RunLog,
                     animation: bool = True) -> WrittenRun:
    """Write the whole results folder of a run into `out` (existing and empty)."""
    from hapc_drake.results.plots import write_figures  # deferred: workers import what they use
    from hapc_drake.results.tables import align, write_results

    summary = write_results(out, loaded, log)
    ticks = align(log, len(loaded.scenario.channels))
    files = write_figures(out, ticks, loaded)
    animation_s = 0.0
    if animation:
        from hapc_drake.animation.recording import write_animation

        path, animation_s = write_animation(out, ticks, loaded)
        files.append(path)
    return WrittenRun(summary, files, animation_s)
