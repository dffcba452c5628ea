"""`hapc simulate SCENARIO`: simulate a scenario and write its results folder."""

import argparse
import functools
import sys
import time

from hapc_drake.cli.common import (
    claim_out,
    mark_complete,
    overrides_argument,
    overrides_of,
    progress_bar,
    release_out,
    results_folder_arguments,
    subject_argument,
)
from hapc_drake.cli.numbers import number
from hapc_drake.config.limits import MAX_SIMULATED_S
from hapc_drake.results.opensim_files import EXTERNAL_LOADS


def cmd_simulate(args: argparse.Namespace) -> int:
    """Load and check the scenario, simulate it, write tables, summary and figures."""
    from hapc_drake.config.dotted_paths import overridden  # deferred: keeps --help fast
    from hapc_drake.config.scenario import load_scenario

    # every check, before anything runs
    loaded = overridden(load_scenario(args.scenario, args.subject), overrides_of(args))
    loaded.check_simulated_duration(args.duration)
    out = claim_out(args.out, loaded.scenario.name, args.force, "hapc simulate")
    s = loaded.scenario
    print(f"scenario {s.name} ({loaded.scenario_file}), subject {loaded.subject.name}, "
          f"controller {s.controller.variant}, {loaded.total_cycles} human cycles, "
          f"channels: {', '.join(s.channels) or 'none'}")

    from hapc_drake.run_folder import write_run_folder
    from hapc_drake.sim.simulate import simulate

    live_view = None
    if args.meshcat:
        from hapc_drake.animation.live import add_live_view, live_meshcat

        meshcat = live_meshcat()
        print(f"live view: {meshcat.web_url()} (open it in a browser; the run goes at real "
              "time)", flush=True)
        live_view = functools.partial(add_live_view, loaded=loaded, meshcat=meshcat)
    print("building the diagram (the very first run also compiles the kernels, ~10 s)")
    try:
        log = simulate(loaded, duration_s=args.duration,
                       on_progress=None if args.quiet else progress_bar(sys.stderr),
                       live_view=live_view)
    except Exception:  # an error, before anything is written: the folder is left as it was
        release_out(out)  # (Ctrl-C is no Exception: the folder stays marked unfinished)
        raise
    w = log.wall_s
    print(f"simulated {w['simulated']:.1f} s in {w['simulate']:.2f} s wall "
          f"({w['simulated'] / w['simulate']:.0f}x real time; build {w['build']:.2f} s)")
    started = time.perf_counter()
    written = write_run_folder(out, loaded, log, args.animation)
    summary = written.summary
    results_s = time.perf_counter() - started - written.animation_s
    animation = ""
    if args.animation:
        path = written.files[-1]
        animation = (f", {path.name} in {written.animation_s:.1f} s "
                     f"({path.stat().st_size / 1e6:.1f} MB)")
    mark_complete(out)  # every file is written: the folder is whole
    print(f"wrote results in {results_s:.1f} s{animation}")
    for name, m in [("whole run", summary["whole_run"]), *summary["behaviours"].items()]:
        if m is None:
            print(f"  {name:>12}: not reached in this run")
            continue
        o = m["overall"]
        print(f"  {name:>12}: RMS error {o['rms_tracking_error_deg']:.2f} deg, RMS exo torque "
              f"{o['rms_exo_torque_nm']:.2f} N·m, RMS stimulation {o['rms_stimulation_us']:.1f} "
              f"µs, mean fatigue {o['mean_fatigue']:.4f}")
    print(f"results: {out.resolve()}")
    opensim = ["motion.mot", "controls.sto"] + (
        [EXTERNAL_LOADS] if (out / EXTERNAL_LOADS).exists() else [])
    for f in ["ticks.csv", "cycles.csv", "summary.json", "scenario.yaml", "subject.yaml",
              *opensim, *[p.name for p in written.files]]:
        print(f"  {f}")
    return 0


def add_command(sub: argparse._SubParsersAction) -> None:
    """Declare the command on the `hapc` parser."""
    sim = sub.add_parser("simulate", help="simulate a scenario and write tables and figures",
                         description="Simulate a scenario (a bundled name such as "
                         "'high_low_error', or a path to a YAML file) and write ticks.csv, "
                         "cycles.csv, summary.json, scenario.yaml, PNG figures, OpenSim files and "
                         "animation.html (the run in the browser).")
    sim.add_argument("scenario", help="bundled scenario name or path to a scenario YAML file")
    results_folder_arguments(sim, "results/<scenario>-<date-time>")
    subject_argument(sim)
    overrides_argument(sim)
    sim.add_argument("--duration", type=number(0.1, MAX_SIMULATED_S, "s"), default=None,
                     help="simulate only this many seconds, at most "
                     f"{MAX_SIMULATED_S:g} (default: all the human's cycles)")
    sim.add_argument("--meshcat", action="store_true",
                     help="show the run live in Drake's Meshcat (the URL is printed; the run "
                     "then goes at real time)")
    sim.set_defaults(run=cmd_simulate)
