"""`hapc compare SCENARIO`: the scenario's controller variants side by side."""

import argparse
import signal
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TextIO

from hapc_drake.cli.common import (
    INCOMPLETE,
    ProgressLine,
    UsageError,
    claim_out,
    mark_complete,
    overrides_argument,
    overrides_of,
    results_folder_arguments,
    subject_argument,
)
from hapc_drake.config.typed_yaml import ConfigError
from hapc_drake.results.folder_kinds import FolderFigures, FolderKind

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)  # what stops `hapc compare` (and its workers)


@contextmanager
def _interrupt_on_signals(received: list[int]) -> Iterator[None]:
    """Within the block, the first SIGINT or SIGTERM raises KeyboardInterrupt, so both stop the
    run the same way; every one is appended to `received`, and the later ones raise nothing,
    so a second Ctrl-C cannot cut short the stopping of the workers. Handlers restored after."""
    def stop(signum: int, _frame: object) -> None:
        received.append(signum)
        if len(received) == 1:
            raise KeyboardInterrupt

    previous = {s: signal.signal(s, stop) for s in STOP_SIGNALS}
    try:
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)


class _VariantsProgress:
    """The variants' fractions done on a `ProgressLine` (of the whole run: their mean)."""

    def __init__(self, stream: TextIO, quiet: bool) -> None:
        """Write to `stream`, timing from now."""
        self.line = ProgressLine(stream, quiet)
        self.started = time.perf_counter()

    def show(self, done: dict[str, float]) -> None:
        """Report the fraction done of each variant."""
        elapsed = time.perf_counter() - self.started
        each = " | ".join(f"{v} {100 * f:3.0f}%" for v, f in done.items())
        whole = sum(done.values()) / len(done)
        self.line.show(whole, f"{each}  {elapsed:5.1f} s" if self.line.terminal
                       else f"{100 * whole:3.0f}%: {each}  {elapsed:.1f} s")

    def end(self) -> None:
        """End the redrawn line, so what follows starts on its own."""
        self.line.end()


def cmd_compare(args: argparse.Namespace) -> int:
    """Run every variant the scenario lists in parallel and write the comparison.

    SIGINT (Ctrl-C) and SIGTERM stop it within a second or two: the variants not started are
    cancelled, the running workers terminated, stderr says which variants were done, stopped
    or not started, and the results folder keeps its INCOMPLETE marker, as do the folders of
    the variants cut short. The exit code is the shell's for a process the signal ended,
    128 + its number: 130 for SIGINT, 143 for SIGTERM.
    """
    received: list[int] = []
    with _interrupt_on_signals(received):
        try:
            return _compare(args, received)
        except KeyboardInterrupt:  # before the variants ran, or while the comparison is written
            print(f"hapc: interrupted by {_signal_name(received)} before the comparison was "
                  "complete", file=sys.stderr)
            return _interrupted_exit(received)


def _signal_name(received: list[int]) -> str:
    """The signal that interrupted the run (SIGINT when none was received: a KeyboardInterrupt
    raised otherwise)."""
    return signal.Signals(received[0] if received else signal.SIGINT).name


def _interrupted_exit(received: list[int]) -> int:
    """The exit code of an interrupted run: 128 + the signal's number."""
    return 128 + (received[0] if received else signal.SIGINT)


def _compare(args: argparse.Namespace, received: list[int]) -> int:
    """`cmd_compare` itself; `received`: the stop signals received so far."""
    from hapc_drake.config.dotted_paths import overridden
    from hapc_drake.config.scenario import load_scenario

    overrides = overrides_of(args)
    loaded = overridden(load_scenario(args.scenario, args.subject), overrides)
    s = loaded.scenario
    if not s.variants:
        raise ConfigError(loaded.scenario_file, "variants",
                          "must list the controllers to compare, e.g. [HAPC, HPC, EPC, FPC]")
    if args.jobs is not None and args.jobs < 1:
        raise UsageError(f"--jobs must be >= 1 (got {args.jobs})")
    out = claim_out(args.out, f"{s.name}-compare", args.force, "hapc compare")

    from hapc_drake.comparison.outcome import comparison_tables, write_comparison_files
    from hapc_drake.comparison.runner import Interrupted, run_variants, usable_cpus, worker_count

    jobs = worker_count(args.jobs, len(s.variants))
    asked = "one per CPU" if args.jobs is None else f"asked for {args.jobs}"
    print(f"comparing {', '.join(s.variants)} on scenario {s.name} ({loaded.scenario_file}) "
          f"with {jobs} worker(s) ({asked}; {len(s.variants)} variants, {usable_cpus()} CPUs)",
          flush=True)
    progress = _VariantsProgress(sys.stderr, args.quiet)
    try:
        summaries = run_variants(
            str(loaded.scenario_file), s.variants, out, jobs, progress.show,
            subject=None if args.subject is None else str(loaded.subject_file),
            animation=args.animation, overrides=overrides)
    except Interrupted as stopped:
        progress.end()
        status = f"interrupted by {_signal_name(received)}: {stopped}"
        with (out / INCOMPLETE).open("a", encoding="utf-8") as f:
            f.write(f"stopped: {status}\n")
        print(f"hapc: {status}; no comparison written, {out} stays marked {INCOMPLETE}",
              file=sys.stderr)
        return _interrupted_exit(received)
    progress.end()
    print(f"ran {len(summaries)} variants in {time.perf_counter() - progress.started:.1f} s wall")
    write_comparison_files(out, loaded, *comparison_tables(loaded, summaries))
    mark_complete(out)  # every variant and comparison file is written: the folder is whole
    print((out / "comparison.md").read_text())
    print(f"results: {out.resolve()}")
    for f in ["comparison.md", "comparison.csv", "comparison.json", "comparison.png",
              *[f"{v}/" for v in s.variants]]:
        print(f"  {f}")
    return 0


def _comparison_figures(folder: Path, where: Path) -> FolderFigures:
    """A comparison folder's figures (comparison.replot; deferred: matplotlib only to draw)."""
    from hapc_drake.comparison.replot import comparison_folder

    return comparison_folder(folder, where)


# What `hapc plot` redraws of this command's folder (the command line hands it to hapc plot).
COMPARISON_FOLDER = FolderKind(("comparison.json", "comparison.csv"), "hapc compare",
                               _comparison_figures)


def add_command(sub: argparse._SubParsersAction) -> None:
    """Declare the command on the `hapc` parser."""
    cmp = sub.add_parser("compare", help="run the scenario's controller variants side by side",
                         description="Run every variant the scenario lists (HAPC, HPC, EPC, "
                         "FPC) on the same simulated subject and behaviour, in parallel worker "
                         "processes, and write DIR/<variant>/ (as hapc simulate), "
                         "comparison.csv/.json/.md and comparison.png (normalised to HAPC).")
    cmp.add_argument("scenario", help="bundled scenario name or path (must list `variants`)")
    results_folder_arguments(cmp, "results/<scenario>-compare-<date-time>")
    subject_argument(cmp)
    overrides_argument(cmp)
    cmp.add_argument("--jobs", type=int, default=None,
                     help="worker processes (default: one per CPU; at most one per variant "
                     "and one per CPU)")
    cmp.set_defaults(run=cmd_compare)
