"""`hapc rig SCENARIO`: run the controller on the rig (or its emulators) at 100 Hz against the
wall clock; `hapc report DIR`: remake a session's summary.json and figures from its folder."""

import argparse
import json
from pathlib import Path

from hapc_drake.animation import command as animation_command
from hapc_drake.cli.common import (
    INCOMPLETE,
    CommandError,
    UsageError,
    animation_argument,
    claim_out,
    confined_path,
    confined_paths,
    mark_complete,
    read_claim,
    release_out,
    results_folder_arguments,
    subject_argument,
    while_doing,
)
from hapc_drake.cli.numbers import number
from hapc_drake.config.typed_yaml import ConfigError
from hapc_drake.rig.injection import INJECTABLE, Injection
from hapc_drake.rig.lateness import LATE_CAUSES

EMULATE_CHOICES = ("both", "exo", "stimulator")


def _replay_view(folder: Path, *, speed: float, port: int | None) -> int:
    """`hapc replay DIR --view`: the session played through the live view."""
    from hapc_drake.rig.view.replay import serve_replay

    return serve_replay(folder, speed=speed, port=port)


animation_command.VIEW_REPLAY = _replay_view


def _emulated(args: argparse.Namespace, scenario_default: list[str]) -> set[str]:
    """The devices to emulate: `--emulate`'s, else the scenario's `rig.emulate`; a device flag
    the emulation would ignore is refused (UsageError)."""
    emulate = set(scenario_default) if args.emulate is None else (
        {"exo", "stimulator"} if args.emulate == "both" else {args.emulate})
    for flag, value, device in (("--stimulator-port", args.stimulator_port, "stimulator"),
                                ("--can-channel", args.can_channel, "exo")):
        if value is not None and device in emulate:
            other = "exo" if device == "stimulator" else "stimulator"
            why = "--emulate" if args.emulate is not None else "the scenario's rig.emulate"
            raise UsageError(f"{flag}: the {device} is emulated ({why}), so it would not be "
                             f"used; drop it, or emulate only the {other} (--emulate {other})")
    return emulate


def _refuse_missing_channels(injections: tuple[Injection, ...], channels: list[str]) -> None:
    """An electrode fault must name one of the scenario's channels (UsageError otherwise)."""
    for injection in injections:
        if injection.kind == "electrode" and injection.channel >= len(channels):
            raise UsageError(f"--inject electrode:{injection.channel}: the scenario has "
                             f"{len(channels)} channels (electrode:0 to "
                             f"electrode:{len(channels) - 1})")


EXIT_CODES = {"completed": 0, "operator_stop": 3, "fault": 4}
"""`hapc rig`'s exit code by the session's outcome (2: bad input, before any device opens)."""


def print_timing(summary: dict) -> None:
    """The real-time figures of a session, as the operator reads them."""
    rig = summary["rig"]
    t = rig["timing"]
    print(f"ticks {t['ticks']} at {t['rate_hz']:g} Hz: late ticks {t['late_ticks']} (slots "
          f"skipped {t['skipped_ticks']}); lateness p99 {t['late_p99_ms']} ms, worst "
          f"{t['late_max_ms']} ms; latency p50 {t['latency_p50_ms']} ms, p99 "
          f"{t['latency_p99_ms']} ms, max {t['latency_max_ms']} ms")
    late = rig.get("lateness")
    if late:
        window = late["late_window"]
        print(f"budgets: Exo-H3 link worst {late['exo_link']['worst_ms']} of "
              f"{late['exo_link']['limit_ms']} ms; RehaMove3 answers worst "
              f"{late['stimulator_ack']['worst_ms']} of {late['stimulator_ack']['limit_ms']} "
              f"ms; data age at a command worst {late['data_age']['worst_ms']} of "
              f"{late['data_age']['limit_ms']} ms; late ticks in {window['window_s']:g} s at "
              f"most {window['most_late_in_window']} of {window['late_ticks_allowed']} allowed")
        causes = {k: v for k, v in late.get("late_causes", {}).items() if v}
        if causes:
            print("late ticks by cause: " + ", ".join(f"{k} {v}" for k, v in causes.items())
                  + " (" + "; ".join(f"{k}: {LATE_CAUSES[k]}" for k in causes) + ")")
    if rig.get("realtime"):
        rt = rig["realtime"]
        print(f"real time: scheduling {rt['scheduling']}; memory {rt['memory']}; {rt['cpu']}")
    for f in rig["faults"]:
        where = "" if f["channel"] is None else f" (channel {f['channel']})"
        print(f"fault at {f['time_s']} s: {f['code']}{where}: {f['message']}; safe state in "
              f"{f['to_safe_state_ms']} ms ({'; '.join(f['actions'])})")
    for step in rig["shutdown"]:
        error = f" FAILED: {step['error']}" if step["error"] else ""
        print(f"shutdown: {step['step']} after {step['started_after_ms']} ms, took "
              f"{step['duration_ms']} ms{error}")
    print(f"session ended: {rig['ended']}")


CHECK_DURATION_S = 10.0  # `hapc rig check`'s default timing test
CHECK_IGNORES = (("--inject", lambda a: bool(a.inject)), ("--out", lambda a: a.out is not None),
                 ("--force", lambda a: a.force), ("--quiet", lambda a: a.quiet),
                 ("--no-view", lambda a: not a.view), ("--no-animation", lambda a: not a.animation))
"""The session's flags `hapc rig check` would ignore: (flag, whether it was given)."""
SHOWN_CHARS = 80  # of a bad argument, in its error


def cmd_check(args: argparse.Namespace) -> int:
    """`hapc rig check [SCENARIO]`: the timing test, the devices, the caps, a verdict."""
    from hapc_drake.config.scenario import load_scenario, validate_rig
    from hapc_drake.rig.check import run_check

    for flag, given in CHECK_IGNORES:
        if given(args):
            raise UsageError(f"{flag}: hapc rig check runs no session (it injects nothing, "
                             "writes no folder and serves no view), so it does not take it")
    loaded = load_scenario(args.check_scenario or "rig", args.subject)
    validate_rig(loaded.scenario, loaded.scenario_file, loaded.subject)
    emulate = _emulated(args, loaded.scenario.rig.emulate)
    duration = args.duration or CHECK_DURATION_S
    print(f"checking the rig for {loaded.scenario.name} ({loaded.scenario_file}), subject "
          f"{loaded.subject.name}" + (f"; emulated: {', '.join(sorted(emulate))}" if emulate
                                      else "") + f"; timing test {duration:g} s…", flush=True)
    report = run_check(loaded, duration_s=duration, emulate=emulate,
                       stimulator_port=args.stimulator_port, can_channel=args.can_channel)
    print("\n".join(report.lines()))
    return 0 if not report.problems else 1


def cmd_rig(args: argparse.Namespace) -> int:
    """Check everything, open (or emulate) the devices, run the session, report."""
    from hapc_drake.config.scenario import load_scenario, validate_rig

    if args.scenario == "check":
        return cmd_check(args)
    if args.check_scenario is not None:
        raise UsageError(f"unexpected argument {args.check_scenario[:SHOWN_CHARS]!r} after the "
                         "scenario (only `hapc rig check` takes a second one)")
    loaded = load_scenario(args.scenario, args.subject)
    validate_rig(loaded.scenario, loaded.scenario_file, loaded.subject)
    try:
        injections = tuple(Injection.parse(text) for text in args.inject)
    except ValueError as err:
        raise UsageError(str(err)) from None
    emulate = _emulated(args, loaded.scenario.rig.emulate)
    _refuse_missing_channels(injections, loaded.scenario.channels)
    for injection in injections:
        device = INJECTABLE[injection.kind][0]
        if device is not None and device not in emulate:
            raise UsageError(f"--inject {injection.kind}: needs an emulated {device} "
                             f"(--emulate {device})")
    out = claim_out(args.out, f"{loaded.scenario.name}-rig", args.force, "hapc rig")
    from hapc_drake.rig.session import run_session

    s = loaded.scenario
    print(f"rig session {s.name} ({loaded.scenario_file}), subject {loaded.subject.name}, "
          f"controller {s.controller.variant}, channels {', '.join(s.channels)}; "
          f"Ctrl-C stops (stimulation off first)")
    from hapc_drake.rig.devices.rehamove3 import RehaMove3Error
    from hapc_drake.rig.transports.byte_stream import TransportError
    from hapc_drake.rig.transports.can_bus import CanTransportError

    try:
        summary = run_session(loaded, out, emulate=emulate,
                              stimulator_port=args.stimulator_port,
                              can_channel=args.can_channel, duration_s=args.duration,
                              injections=injections, quiet=args.quiet,
                              animation=args.animation, view=args.view)
    except (TransportError, CanTransportError, RehaMove3Error) as err:
        release_out(out)  # a device that did not open wrote nothing: leave the folder empty
        raise CommandError(f"the rig's devices: {err}") from None
    mark_complete(out)  # summary and figures written: the session folder is whole
    print_timing(summary)
    print(f"session: {out.resolve()}")
    return EXIT_CODES[summary["rig"]["outcome"]]


# The fields of a session's summary.json `rig` block that `hapc report` keeps, and their type.
RIG_FIELDS: dict[str, tuple[type, ...]] = {
    "ended": (str,), "outcome": (str,), "emulated": (list,), "timing": (dict,),
    "lateness": (dict, type(None)), "realtime": (dict, type(None)), "faults": (list,),
    "shutdown": (list,)}
JSON_TYPES = {str: "a string", list: "a list", dict: "an object", type(None): "null"}


def previous_rig(file: Path) -> dict:
    """The `rig` block of a session's summary.json (what only the session could record: its
    timing, faults, shutdown), checked: an unreadable or damaged file is refused naming the
    file and the field (ConfigError, UsageError); none when there is no summary.json."""
    from hapc_drake.config.typed_yaml import short

    if not file.exists():
        return {}
    try:
        data = json.loads(file.read_text(encoding="utf-8"))
    except UnicodeDecodeError:
        raise UsageError(f"{file}: not UTF-8 text; a session's summary.json is JSON (delete "
                         "it to remake it from ticks.csv, without the session's own record)"
                         ) from None
    except json.JSONDecodeError as err:
        raise UsageError(f"{file}: not JSON ({err.msg} at line {err.lineno}, column "
                         f"{err.colno}); delete it to remake it from ticks.csv, without the "
                         "session's own record") from None
    if not isinstance(data, dict):
        raise ConfigError(file, "(top level)", f"must be a JSON object, not {short(data)}")
    if "rig" not in data:
        raise ConfigError(file, "rig", "missing: not a rig session's summary (a simulation's?)")
    rig = data["rig"]
    if not isinstance(rig, dict):
        raise ConfigError(file, "rig", f"must be an object, not {short(rig)}")
    for key, kinds in RIG_FIELDS.items():
        if key in rig and not isinstance(rig[key], kinds):
            allowed = " or ".join(JSON_TYPES[k] for k in kinds)
            raise ConfigError(file, f"rig.{key}", f"must be {allowed}, not {short(rig[key])}")
    if "outcome" in rig and rig["outcome"] not in EXIT_CODES:
        raise ConfigError(file, "rig.outcome", f"must be one of {', '.join(EXIT_CODES)}, not "
                          f"{short(rig['outcome'])}")
    return rig


def report_files() -> tuple[str, ...]:
    """The files `hapc report` writes into a session folder (some only when the data allow)."""
    from hapc_drake.animation import ANIMATION_FILE
    from hapc_drake.results.opensim_files import EXTERNAL_LOADS
    from hapc_drake.results.plots import RUN_FIGURES
    from hapc_drake.results.session_figure import FIGURE

    return ("summary.json", *(name for name, _, _ in RUN_FIGURES), FIGURE, "motion.mot",
            "controls.sto", EXTERNAL_LOADS, ANIMATION_FILE)


def _stamps(paths: list[Path]) -> dict[Path, int | None]:
    """Each file's modification time (ns), None when it is absent."""
    return {p: p.stat().st_mtime_ns if p.exists() else None for p in paths}


def report_lines(folder: Path, summary: dict, recorded: bool, written: list[str]) -> list[str]:
    """What `hapc report` read and wrote, and the session's headline figures, in words."""
    whole = summary["whole_run"]
    ticks = f"{whole['duration_s']:g} s of ticks" if whole else "fewer than two ticks"
    record = "the session's own record in summary.json" if recorded else "no summary.json"
    cycles = ", ".join(f"{leg} {n}" for leg, n in summary["cycles_completed"].items())
    lines = [f"hapc report {folder}: read ticks.csv ({ticks}), scenario.yaml (scenario "
             f"{summary['scenario']}, controller {summary['variant']}) and {record}",
             f"  session ended: {summary['rig']['ended']}; gait cycles completed: {cycles}"]
    if whole:
        o = whole["overall"]
        lines.append(f"  whole session: RMS tracking error {o['rms_tracking_error_deg']:.2f} "
                     f"deg, RMS exo torque {o['rms_exo_torque_nm']:.2f} N·m, RMS stimulation "
                     f"{o['rms_stimulation_us']:.1f} µs, mean fatigue {o['mean_fatigue']:.4f} "
                     "(controller estimate)")
    else:
        lines.append("  no figures: the session has fewer than two ticks")
    lines.append(f"wrote {len(written)} files into {folder}: {', '.join(written)}")
    return lines


def cmd_report(args: argparse.Namespace) -> int:
    """Remake summary.json and the figures of a session folder from its files; a folder that
    is not a rig session's, a damaged summary.json, or a file to write that is a symbolic link
    out of the folder is refused before anything is written."""
    from hapc_drake.config.scenario import load_scenario
    from hapc_drake.results.ticks_csv import SESSION_COLUMNS, TICKS, is_rig_session, read_header
    from hapc_drake.rig.recording import write_session_report

    folder = args.folder
    if not (folder / TICKS).is_file() or not (folder / "scenario.yaml").is_file():
        raise FileNotFoundError(f"{folder}: not a rig session folder (needs {TICKS} and "
                                "scenario.yaml)")
    with while_doing(f"hapc report: reading {folder / TICKS}"):
        header = read_header(confined_path(folder, TICKS, "hapc report: reading"))
    if not is_rig_session(header):
        raise CommandError(f"{folder}: not a rig session folder: its {TICKS} has no "
                           f"{' or '.join(sorted(SESSION_COLUMNS))} column (a simulation's "
                           f"results folder? hapc plot {folder} redraws its figures); nothing "
                           "was changed")
    claim = read_claim(folder)
    if claim is not None and claim.running():
        raise CommandError(f"{folder}: the session is still running ({claim}); report it once "
                           "it has ended")
    outputs = confined_paths(folder, report_files(), "hapc report: writing")
    with while_doing(f"hapc report: reading {folder / 'summary.json'}"):
        rig = previous_rig(outputs[0])
    recorded = bool(rig)
    rig.setdefault("ended", "unknown (no summary.json: the session did not end cleanly)")
    loaded = load_scenario(str(confined_path(folder, "scenario.yaml", "hapc report: reading")))
    before = _stamps(outputs)
    try:
        with while_doing(f"hapc report: writing the report into {folder}"):
            summary = write_session_report(folder, loaded, rig, args.animation)
    except ValueError as err:
        named = str(folder) in str(err)
        raise UsageError(str(err) if named else f"hapc report {folder}: {err}") from None
    after = _stamps(outputs)
    written = [p.name for p in outputs if after[p] is not None and after[p] != before[p]]
    print("\n".join(report_lines(folder, summary, recorded, written)))
    if claim is not None:
        print(f"session interrupted: {folder / INCOMPLETE} is there ({claim}): the session did "
              "not end cleanly, this report covers the ticks it recorded; the marker stays")
    return 0


def add_command(sub: argparse._SubParsersAction) -> None:
    """Declare `hapc rig` and `hapc report` on the `hapc` parser."""
    rig = sub.add_parser(
        "rig", help="run the controller on the rig (RehaMove3 + Exo-H3) or their emulators",
        description="Run the scenario's controller on the rig at the controller rate against "
        "the wall clock, with the watchdog and safety limits, and record the session "
        "(ticks.csv, cycles.csv flushed every second; summary.json, figures at the end). "
        "Ctrl-C, SIGTERM or the live view's Stop button stops cleanly: Ll_stop first, then the "
        "exoskeleton motor-stopped. Exit code 0: completed; 3: operator stop; 4: a fault put "
        "the rig in its safe state; 2: bad input (before any device opens).")
    rig.add_argument("scenario", help="bundled scenario (rig, rig_emulated) or a YAML path; "
                     "`check` runs the pre-session check instead (hapc rig check [SCENARIO]: "
                     "a timing test of this machine at the scenario's rate, the devices found "
                     "and answering, the safety caps in words, a verdict; exit code 1 when not "
                     "ready; a scenario file named check: give it as ./check)")
    rig.add_argument("check_scenario", nargs="?", default=None, metavar="SCENARIO",
                     help="with `check`: the scenario to check for (default: rig)")
    rig.add_argument("--emulate", nargs="?", const="both", choices=EMULATE_CHOICES,
                     default=None, help="emulate both devices (no value), or only `exo` or "
                     "`stimulator` (default: the scenario's rig.emulate)")
    rig.add_argument("--stimulator-port", default=None,
                     help="the RehaMove3's serial device (default: rig.stimulator.port)")
    rig.add_argument("--can-channel", default=None,
                     help="the Exo-H3's CAN channel (default: rig.exo.channel)")
    rig.add_argument("--duration", type=number(0.1, 24 * 3600.0, "s"), default=None,
                     help="stop after this many seconds (default: the scenario's duration_s, "
                     f"else until Ctrl-C); with `check`, the timing test's (default "
                     f"{CHECK_DURATION_S:g} s)")
    rig.add_argument("--inject", action="append", default=[], metavar="KIND@S",
                     help="inject a fault into an emulated device at S seconds (repeatable): "
                     + "; ".join(f"{k}: {v[1]}" for k, v in INJECTABLE.items()))
    rig.add_argument("--no-view", dest="view", action="store_false",
                     help="do not serve the operator's live view on localhost")
    results_folder_arguments(rig, "results/<scenario>-rig-<date-time>")
    subject_argument(rig)
    rig.set_defaults(run=cmd_rig)
    report = sub.add_parser("report", help="remake a rig session's summary, figures and "
                            "animation",
                            description="Read a rig session folder (ticks.csv, scenario.yaml) "
                            "and write summary.json, the figures, the OpenSim files and "
                            "animation.html again, e.g. after a crash.")
    report.add_argument("folder", type=Path, help="the session folder")
    animation_argument(report)
    report.set_defaults(run=cmd_report)
