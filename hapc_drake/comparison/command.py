"""`hapc compare SCENARIO`: the scenario's controller variants side by side."""

import argparse
import sys
import time

from hapc_drake.cli.common import (
    UsageError,
    prepare_out,
    results_folder_arguments,
    subject_argument,
)
from hapc_drake.config.typed_yaml import ConfigError


def cmd_compare(args: argparse.Namespace) -> int:
    """Run every variant the scenario lists in parallel and write the comparison."""
    from hapc_drake.config.scenario import load_scenario

    loaded = load_scenario(args.scenario, args.subject)
    s = loaded.scenario
    if not s.variants:
        raise ConfigError(loaded.scenario_file, "variants",
                          "must list the controllers to compare, e.g. [HAPC, HPC, EPC, FPC]")
    if args.jobs is not None and args.jobs < 1:
        raise UsageError(f"--jobs must be >= 1 (got {args.jobs})")
    out = prepare_out(args.out, f"{s.name}-compare", args.force)
    print(f"comparing {', '.join(s.variants)} on scenario {s.name} ({loaded.scenario_file}); "
          f"{args.jobs or 'one per core'} worker(s)")

    from hapc_drake.comparison.runner import run_variants
    from hapc_drake.comparison.tables import (
        hpc_to_hapc_changes,
        joint_muscles,
        normalised_table,
        write_comparison,
    )
    from hapc_drake.results.plots import figure_comparison

    def show(done: dict[str, float]) -> None:
        if not args.quiet:
            line = " | ".join(f"{v} {100 * f:3.0f}%" for v, f in done.items())
            sys.stderr.write(f"\r  {line}  {time.perf_counter() - started:5.1f} s")
            sys.stderr.flush()

    started = time.perf_counter()
    summaries = run_variants(str(loaded.scenario_file), s.variants, out, args.jobs, show,
                             subject=None if args.subject is None else str(loaded.subject_file))
    if not args.quiet:
        sys.stderr.write("\n")
    print(f"ran {len(summaries)} variants in {time.perf_counter() - started:.1f} s wall")
    by_joint = joint_muscles(s.channels, loaded.subject.muscles)
    table = normalised_table(summaries, by_joint)
    changes = (hpc_to_hapc_changes(summaries, by_joint, s.reported_changes_percent)
               if {"HAPC", "HPC"} <= set(s.variants) else None)
    write_comparison(out, table, changes, s.name)
    figure_comparison(table, out / "comparison.png", f"{s.name}: variants normalised to HAPC")
    print((out / "comparison.md").read_text())
    print(f"results: {out.resolve()}")
    for f in ["comparison.md", "comparison.csv", "comparison.json", "comparison.png",
              *[f"{v}/" for v in s.variants]]:
        print(f"  {f}")
    return 0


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
    cmp.add_argument("--jobs", type=int, default=None,
                     help="worker processes (default: one per core)")
    cmp.set_defaults(run=cmd_compare)
