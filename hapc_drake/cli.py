"""The `hapc` command line: `hapc simulate SCENARIO [--out DIR]` and friends."""

import argparse
import sys
import time
from datetime import datetime
from pathlib import Path

from hapc_drake import __version__
from hapc_drake.data_files import scenarios_dir
from hapc_drake.typed_yaml import ConfigError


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
    log = simulate(loaded, duration_s=args.duration, progress=not args.quiet)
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


def cmd_scenarios(_: argparse.Namespace) -> int:
    """List the bundled scenarios."""
    for file in sorted(scenarios_dir().glob("*.yaml")):
        print(f"{file.stem:24s} {file}")
    return 0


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
    sim.add_argument("--out", type=Path, default=None,
                     help="results folder (default: results/<scenario>-<date-time>); must be "
                     "new or empty")
    sim.add_argument("--force", action="store_true",
                     help="if --out exists and is not empty, rename it aside and continue")
    sim.add_argument("--duration", type=float, default=None,
                     help="simulate only this many seconds (default: all the human's cycles)")
    sim.add_argument("--quiet", action="store_true", help="no progress bar")
    sim.set_defaults(run=cmd_simulate)
    lst = sub.add_parser("scenarios", help="list the bundled scenarios")
    lst.set_defaults(run=cmd_scenarios)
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
