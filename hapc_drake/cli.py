"""The `hapc` command line: `hapc simulate SCENARIO [--out DIR]` and friends."""

import argparse
import sys
import time
from datetime import datetime
from pathlib import Path

from hapc_drake import __version__
from hapc_drake.data_files import SHARED_REFERENCE, scenarios_dir
from hapc_drake.identification import cli as identification_cli
from hapc_drake.typed_yaml import ConfigError


def progress_bar(stream):
    """A progress callback drawing one updating line on `stream` (a terminal)."""
    def show(fraction: float, elapsed: float) -> None:
        width = 30
        done = int(width * fraction)
        stream.write(f"\r  simulating [{'#' * done}{'.' * (width - done)}] {100 * fraction:5.1f}%"
                     f" {elapsed:5.1f} s")
        if fraction >= 1.0:
            stream.write("\n")
        stream.flush()
    return show


class UsageError(ValueError):
    """A command-line argument outside what is allowed."""


def _prepare_out(out: Path | None, name: str, force: bool) -> Path:
    """The results folder: new, or empty; an existing non-empty one is kept aside (--force)
    or refused — never overwritten."""
    if out is None:
        out = Path("results") / f"{name}-{datetime.now():%Y%m%d-%H%M%S}"
    if out.exists() and not out.is_dir():
        raise FileExistsError(f"--out {out}: exists and is not a folder")
    if out.is_dir() and any(out.iterdir()):
        if not force:
            raise FileExistsError(
                f"--out {out}: folder exists and is not empty; choose another --out, or pass "
                "--force to move the old folder aside (it is renamed, not deleted)")
        aside = out.with_name(f"{out.name}.old-{datetime.now():%Y%m%d-%H%M%S-%f}")
        out.rename(aside)
        print(f"moved the existing {out} to {aside}")
    out.mkdir(parents=True, exist_ok=True)
    return out


def cmd_simulate(args: argparse.Namespace) -> int:
    """Load and check the scenario, simulate it, write tables, summary and figures."""
    from hapc_drake.scenario import load_scenario  # deferred: keeps --help fast

    loaded = load_scenario(args.scenario)  # every check happens before anything runs
    if args.duration is not None and args.duration <= 0:
        raise UsageError(f"--duration must be > 0 s (got {args.duration})")
    out = _prepare_out(args.out, loaded.scenario.name, args.force)
    s = loaded.scenario
    print(f"scenario {s.name} ({loaded.scenario_file}), subject {loaded.subject.name}, "
          f"controller {s.controller.variant}, {loaded.total_cycles} human cycles, "
          f"channels: {', '.join(s.channels) or 'none'}")

    from hapc_drake.plots import write_figures
    from hapc_drake.results import align, write_results
    from hapc_drake.simulate import simulate

    print("building the diagram (the very first run also compiles the kernels, ~10 s)")
    log = simulate(loaded, duration_s=args.duration,
                   on_progress=None if args.quiet else progress_bar(sys.stderr))
    w = log.wall_s
    print(f"simulated {w['simulated']:.1f} s in {w['simulate']:.2f} s wall "
          f"({w['simulated'] / w['simulate']:.0f}x real time; build {w['build']:.2f} s)")
    started = time.perf_counter()
    summary = write_results(out, loaded, log)
    figures = write_figures(out, align(log, len(s.channels)), loaded)
    print(f"wrote results in {time.perf_counter() - started:.1f} s")
    for name, m in [("whole run", summary["whole_run"]), *summary["behaviours"].items()]:
        if m is None:
            print(f"  {name:>12}: not reached in this run")
            continue
        o = m["overall"]
        print(f"  {name:>12}: RMS error {o['rms_tracking_error_deg']:.2f} deg, RMS exo torque "
              f"{o['rms_exo_torque_nm']:.2f} N·m, RMS stimulation {o['rms_stimulation_us']:.1f} "
              f"µs, mean fatigue {o['mean_fatigue']:.4f}")
    print(f"results: {out.resolve()}")
    for f in ["ticks.csv", "cycles.csv", "summary.json", "scenario.yaml", "subject.yaml",
              *[p.name for p in figures]]:
        print(f"  {f}")
    return 0


def cmd_compare(args: argparse.Namespace) -> int:
    """Run every variant the scenario lists in parallel and write the comparison."""
    from hapc_drake.scenario import load_scenario

    loaded = load_scenario(args.scenario)
    s = loaded.scenario
    if not s.variants:
        raise ConfigError(loaded.scenario_file, "variants",
                          "must list the controllers to compare, e.g. [HAPC, HPC, EPC, FPC]")
    if args.jobs is not None and args.jobs < 1:
        raise UsageError(f"--jobs must be >= 1 (got {args.jobs})")
    out = _prepare_out(args.out, f"{s.name}-compare", args.force)
    print(f"comparing {', '.join(s.variants)} on scenario {s.name} ({loaded.scenario_file}); "
          f"{args.jobs or 'one per core'} worker(s)")

    from hapc_drake.compare import run_variants
    from hapc_drake.comparison import (
        hpc_to_hapc_changes,
        joint_muscles,
        normalised_table,
        write_comparison,
    )
    from hapc_drake.plots import figure_comparison

    def show(done: dict[str, float]) -> None:
        if not args.quiet:
            line = " | ".join(f"{v} {100 * f:3.0f}%" for v, f in done.items())
            sys.stderr.write(f"\r  {line}  {time.perf_counter() - started:5.1f} s")
            sys.stderr.flush()

    started = time.perf_counter()
    summaries = run_variants(str(loaded.scenario_file), s.variants, out, args.jobs, show)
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


def cmd_bench(args: argparse.Namespace) -> int:
    """Run the benchmark cases, print the table and write the JSON."""
    import json

    from hapc_drake.benchmark import run_bench, table

    if args.out is not None and args.out.exists():
        raise FileExistsError(f"--out {args.out}: exists; choose a new file name")
    result = run_bench(args.quick, args.osim)
    print(table(result))
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(result, indent=2) + "\n")
        print(f"wrote {args.out.resolve()}")
    return 0


def cmd_scenarios(_: argparse.Namespace) -> int:
    """List the bundled scenarios."""
    for file in sorted(scenarios_dir().glob("*.yaml")):
        print(f"{file.stem:24s} {file}")
    return 0


def _results_folder_arguments(parser: argparse.ArgumentParser, default: str) -> None:
    """--out, --force and --quiet, shared by the commands that write a results folder."""
    parser.add_argument("--out", type=Path, default=None,
                        help=f"results folder (default: {default}); must be new or empty")
    parser.add_argument("--force", action="store_true",
                        help="if --out exists and is not empty, rename it aside and continue")
    parser.add_argument("--quiet", action="store_true", help="no progress display")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="hapc", description="Hybrid adaptive path control (HAPC) of a patient, an "
        "exoskeleton and FES: simulate the paper's scenarios on Drake.")
    parser.add_argument("--version", action="version", version=f"hapc-drake {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    sim = sub.add_parser("simulate", help="simulate a scenario and write tables and figures",
                         description="Simulate a scenario (a bundled name such as "
                         "'high_low_error', or a path to a YAML file) and write ticks.csv, "
                         "cycles.csv, summary.json, scenario.yaml and PNG figures.")
    sim.add_argument("scenario", help="bundled scenario name or path to a scenario YAML file")
    _results_folder_arguments(sim, "results/<scenario>-<date-time>")
    sim.add_argument("--duration", type=float, default=None,
                     help="simulate only this many seconds (default: all the human's cycles)")
    sim.set_defaults(run=cmd_simulate)
    cmp = sub.add_parser("compare", help="run the scenario's controller variants side by side",
                         description="Run every variant the scenario lists (HAPC, HPC, EPC, "
                         "FPC) on the same simulated subject and behaviour, in parallel worker "
                         "processes, and write DIR/<variant>/ (as hapc simulate), "
                         "comparison.csv/.json/.md and comparison.png (normalised to HAPC).")
    cmp.add_argument("scenario", help="bundled scenario name or path (must list `variants`)")
    _results_folder_arguments(cmp, "results/<scenario>-compare-<date-time>")
    cmp.add_argument("--jobs", type=int, default=None,
                     help="worker processes (default: one per core)")
    cmp.set_defaults(run=cmd_compare)
    bench = sub.add_parser("bench", help="speed benchmarks (and the OpenSim peer)",
                           description="Time the 64-cycle HAPC scenario (with its deviation "
                           "from a 1 ms reference run), a 10-minute pilot run, the controller "
                           "per 100 Hz tick, the parallel four-variant comparison, and the "
                           "same simulation in OpenSim (needs `pip install .[peer]`; skipped "
                           "otherwise). Takes a few minutes; --quick a shorter version.")
    bench.add_argument("--out", type=Path, default=None, help="write the results as JSON here")
    bench.add_argument("--quick", action="store_true", help="short runs (about a minute)")
    osim = SHARED_REFERENCE / "gait10dof18musc.osim"
    bench.add_argument("--osim", type=Path, default=osim,
                       help=f"OpenSim model for the peer case (default {osim})")
    bench.set_defaults(run=cmd_bench)
    lst = sub.add_parser("scenarios", help="list the bundled scenarios")
    lst.set_defaults(run=cmd_scenarios)
    identification_cli.add_commands(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.run(args)
    except (ConfigError, FileNotFoundError, FileExistsError, UsageError) as err:
        print(f"hapc: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("hapc: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
