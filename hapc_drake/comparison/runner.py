"""Run every controller variant a scenario lists on the same subject and behaviour (same seed),
each in a worker process: Drake diagrams do not pickle, so each worker builds its own from the
scenario file, simulates it and writes the usual results folder.

The workers stop when told: a Ctrl-C or a stop signal in the main process (a KeyboardInterrupt
there) cancels the variants not started, terminates the running workers at once and raises
`Interrupted`, saying which variants were done; a worker whose main process died without
stopping it (even by SIGKILL) notices within a second and exits by itself."""

import dataclasses
import multiprocessing
import os
import signal
import threading
import time
import traceback
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from multiprocessing.connection import Connection, wait
from multiprocessing.process import BaseProcess
from pathlib import Path

from hapc_drake.cli.common import INCOMPLETE, claim_out, mark_complete
from hapc_drake.config.dotted_paths import overridden
from hapc_drake.config.scenario import LoadedScenario, load_scenario
from hapc_drake.sim.errors import SimulationDivergedError

SIMULATION_SHARE = 0.9  # of a variant's progress; writing its tables and figures is the rest
POLL_S = 0.25  # how often the main process reports progress while it waits for the workers
ORPHAN_POLL_S = 0.5  # how often a worker checks that its main process is still there
ORPHANED_EXIT = 70  # a worker's exit status when it stops because its main process died
STOP_GRACE_S = 1.0  # a terminated worker's time to exit before it is killed


class VariantError(RuntimeError):
    """A variant's worker raised (its traceback is in the message) or died."""


class Interrupted(KeyboardInterrupt):
    """`run_variants` was stopped by a KeyboardInterrupt (Ctrl-C, or a signal made into one):
    what was done, what was stopped (with its progress) and what never started; a
    KeyboardInterrupt still, for callers that do not look further."""

    def __init__(self, done: list[str], stopped: dict[str, float], not_started: list[str],
                 marked: list[str]) -> None:
        """The variants in each state; `marked`: the stopped ones whose folder was written."""
        super().__init__(done, stopped, not_started, marked)
        self.done, self.stopped, self.not_started, self.marked = done, stopped, not_started, marked

    def __str__(self) -> str:
        """E.g. `HAPC done, HPC stopped at 95% (HPC/ marked INCOMPLETE), EPC and FPC not
        started`."""
        parts = [f"{_listing(self.done)} done"] if self.done else []
        parts += [f"{v} stopped at {100 * f:.0f}%"
                  + (f" ({v}/ marked {INCOMPLETE})" if v in self.marked else "")
                  for v, f in self.stopped.items()]
        if self.not_started:
            parts.append(f"{_listing(self.not_started)} not started")
        return ", ".join(parts)


def _listing(names: list[str]) -> str:
    """`A`, `A and B`, `A, B and C`."""
    return " and ".join([", ".join(names[:-1]), names[-1]] if len(names) > 1 else names)


def usable_cpus() -> int:
    """The CPUs this process may run on (its affinity mask, where the system has one)."""
    if hasattr(os, "sched_getaffinity"):
        return len(os.sched_getaffinity(0))
    return os.cpu_count() or 1


def worker_count(jobs: int | None, variants: int) -> int:
    """The workers actually used for `jobs` asked (None: one per CPU): at most one per variant
    and one per CPU, as more would only share the cores, each holding a whole diagram."""
    cpus = usable_cpus()
    return max(1, min(jobs or cpus, variants, cpus))


def variant_scenario(loaded: LoadedScenario, variant: str) -> LoadedScenario:
    """The same scenario with another controller variant."""
    scenario = loaded.scenario
    controller = dataclasses.replace(scenario.controller, variant=variant)
    return dataclasses.replace(loaded, scenario=dataclasses.replace(
        scenario, controller=controller, name=f"{scenario.name}_{variant}"))


def run_variant(scenario: str, variant: str, out: Path, progress=None,
                subject: str | None = None, animation: bool = True,
                overrides: dict[str, float] | None = None) -> dict:
    """Simulate one variant and write its results folder (with animation.html unless not
    `animation`), marked INCOMPLETE until every file is written; returns its summary.
    `progress`, when given, is a queue receiving (variant, fraction done); `subject` replaces
    the scenario's; `overrides` set fields by dotted path (checked in the main process)."""
    from hapc_drake.sim.simulate import simulate  # deferred: workers import what they use

    loaded = variant_scenario(overridden(load_scenario(scenario, subject), overrides or {}),
                              variant)

    def report(fraction: float, _elapsed: float = 0.0) -> None:
        if progress is not None:
            progress.put((variant, fraction))

    log = simulate(loaded, on_progress=lambda f, e: report(SIMULATION_SHARE * f))
    if out.exists():
        raise FileExistsError(f"{out}: exists; a variant's folder must be new")
    summary = write_variant_folder(out, variant, loaded, log, animation)
    report(1.0)
    return summary


def write_variant_folder(out: Path, variant: str, loaded: LoadedScenario, log,
                         animation: bool) -> dict:
    """A variant's results folder, claimed (INCOMPLETE) until every file is written; returns
    its summary."""
    from hapc_drake.run_folder import write_run_folder

    claim_out(out, variant, False, f"hapc compare (variant {variant})")
    summary = write_run_folder(out, loaded, log, animation).summary
    mark_complete(out)
    return summary


class _Progress:
    """The queue `run_variant` reports to, sending each update to the main process."""

    def __init__(self, conn: Connection) -> None:
        """Report on `conn`."""
        self.conn = conn

    def put(self, update: tuple[str, float]) -> None:
        """Send one (variant, fraction done)."""
        self.conn.send(("progress", *update))


def _exit_with_parent(parent: int) -> None:
    """Exit this worker at once when it is orphaned: its main process died without stopping it
    (SIGKILL, a crash), so nobody would read what it computes."""
    while os.getppid() == parent:
        time.sleep(ORPHAN_POLL_S)
    os._exit(ORPHANED_EXIT)


def _work(conn: Connection, parent: int, scenario: str, out: Path, subject: str | None,
          animation: bool, overrides: dict[str, float]) -> None:
    """A worker process: runs the variants the main process sends until it sends None (or goes
    away), answering each with its summary, or its traceback and then exiting."""
    threading.Thread(target=_exit_with_parent, args=(parent,), daemon=True).start()
    progress = _Progress(conn)
    try:
        while (variant := conn.recv()) is not None:
            try:
                summary = run_variant(scenario, variant, out / variant, progress, subject,
                                      animation, overrides)
            except SimulationDivergedError as err:  # the scenario's fault: said in one line
                conn.send(("diverged", variant, str(err)))
            except Exception:
                conn.send(("failed", variant, traceback.format_exc()))
                return
            conn.send(("done", variant, summary))
    except (EOFError, BrokenPipeError):  # the main process is gone: nobody to answer
        return


@contextmanager
def _sigint_ignored() -> Iterator[None]:
    """Within the block (starting a worker: milliseconds, a Ctrl-C then is lost), ignore SIGINT,
    so the worker starts ignoring it (an ignored signal stays ignored through exec): a
    terminal's Ctrl-C reaches the whole process group, and only the main process should act on
    it. Off the main thread, where handlers cannot be set, the block runs as it is."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


@dataclasses.dataclass
class _Worker:
    """A worker process, the main process's end of its pipe, and the variant it runs."""

    process: BaseProcess
    conn: Connection
    variant: str | None = None

    def give(self, todo: list[str]) -> None:
        """Send the next variant to run, or None (exit) when there is none left."""
        self.variant = todo.pop(0) if todo else None
        self.conn.send(self.variant)


def _start(context: multiprocessing.context.BaseContext, scenario: str, out: Path,
           subject: str | None, animation: bool, overrides: dict[str, float]) -> _Worker:
    """A new worker (daemonic: multiprocessing ends it too if the main process exits)."""
    ours, theirs = context.Pipe()
    process = context.Process(target=_work, args=(theirs, os.getpid(), scenario, out, subject,
                                                  animation, overrides), daemon=True)
    with _sigint_ignored():
        process.start()
    theirs.close()
    return _Worker(process, ours)


def _collect(workers: list[_Worker], fractions: dict[str, float], summaries: dict[str, dict],
             todo: list[str]) -> None:
    """For POLL_S (less once no worker is busy), act on the busy workers' news as it comes:
    progress, a finished variant (its worker gets the next), a failure or a worker that died
    (VariantError)."""
    deadline = time.monotonic() + POLL_S
    while (busy := [w for w in workers if w.variant is not None]) and \
            (left := deadline - time.monotonic()) > 0:
        wait([w.conn for w in busy] + [w.process.sentinel for w in busy], timeout=left)
        for w in busy:
            while w.conn.poll():
                kind, variant, value = w.conn.recv()
                if kind == "progress":
                    fractions[variant] = value
                elif kind == "done":
                    fractions[variant], summaries[variant] = 1.0, value
                    w.give(todo)
                elif kind == "diverged":
                    raise SimulationDivergedError(f"variant {variant}: {value}")
                else:
                    raise VariantError(f"variant {variant} failed in its worker process:\n"
                                       f"{value}")
            if w.variant is not None and not w.process.is_alive() and not w.conn.poll():
                raise VariantError(f"variant {w.variant}: its worker process died (exit code "
                                    f"{w.process.exitcode})")


def _stop(workers: list[_Worker], patience: float = 0.0) -> None:
    """End the workers: wait up to `patience` s for them to exit (they were told to), then
    terminate the rest and kill those still there after STOP_GRACE_S."""
    deadline = time.monotonic() + patience
    for w in workers:
        w.process.join(max(0.0, deadline - time.monotonic()))
    for w in workers:
        if w.process.is_alive():
            w.process.terminate()
    deadline = time.monotonic() + STOP_GRACE_S
    for w in workers:
        w.process.join(max(0.0, deadline - time.monotonic()))
        if w.process.is_alive():
            w.process.kill()
            w.process.join()
        w.conn.close()


def _mark_stopped(out: Path, variants: list[str], why: str) -> list[str]:
    """Add why they stopped to the INCOMPLETE markers of the stopped variants' folders (those
    written so far); returns those variants."""
    marked = [v for v in variants if (out / v / INCOMPLETE).is_file()]
    for v in marked:
        with (out / v / INCOMPLETE).open("a", encoding="utf-8") as f:
            f.write(f"stopped: {why}\n")
    return marked


def run_variants(scenario: str, variants: list[str], out: Path, jobs: int | None = None,
                 on_progress: Callable[[dict[str, float]], None] | None = None,
                 subject: str | None = None, animation: bool = True,
                 overrides: dict[str, float] | None = None) -> dict[str, dict]:
    """Run `variants` of `scenario` in `worker_count(jobs, ...)` worker processes into
    out/<variant>/ (`subject` replacing the scenario's, `overrides` set by dotted path;
    animation.html unless not `animation`);
    returns the summaries by variant (in the order given). On a KeyboardInterrupt the workers
    are stopped and `Interrupted` raised; a failed variant stops the others and raises
    VariantError; either way the folders of the variants cut short keep their INCOMPLETE
    marker."""
    context = multiprocessing.get_context("spawn")  # fresh interpreters: nothing inherited
    fractions = dict.fromkeys(variants, 0.0)
    summaries: dict[str, dict] = {}
    todo = list(variants)
    workers: list[_Worker] = []
    try:
        for _ in range(worker_count(jobs, len(variants))):
            workers.append(_start(context, scenario, out, subject, animation, overrides or {}))
        for w in workers:
            w.give(todo)
        while len(summaries) < len(variants):
            _collect(workers, fractions, summaries, todo)
            if on_progress is not None:
                on_progress(fractions)
        _stop(workers, patience=5.0)  # all were told to exit
    except BaseException as err:
        _stop(workers)  # first: nothing may write into the folders any more
        running = [w.variant for w in workers if w.variant is not None]
        why = ("interrupted" if isinstance(err, KeyboardInterrupt)
               else f"stopped by an error ({type(err).__name__})")
        marked = _mark_stopped(out, running, f"hapc compare was {why} before this variant "
                               "finished; its files are partial")
        if isinstance(err, KeyboardInterrupt):
            stopped = {v: fractions[v] for v in variants if v in running}
            raise Interrupted([v for v in variants if v in summaries], stopped, todo,
                              marked) from err
        raise
    return {v: summaries[v] for v in variants}
