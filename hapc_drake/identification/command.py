"""`hapc protocol identify` (write the §III-C schedule) and `hapc identify` (fit a recording
into a subject file, or with --synthetic make a recording from known parameters)."""

from __future__ import annotations

import argparse
from pathlib import Path

from hapc_drake.ceilings import PULSE_WIDTH_US as PW
from hapc_drake.cli.common import (
    CommandError,
    UsageError,
    check_out_file,
    quoted_name,
    while_doing,
)
from hapc_drake.cli.numbers import number


def _refuse_existing(path: Path, force: bool, option: str, *, confined: bool = False) -> None:
    """Refuse an output file that cannot be written (see `check_out_file`), or that exists
    without --force."""
    check_out_file(path, option, confined=confined)
    if path.exists() and not force:
        raise FileExistsError(f"{option} {path}: exists; choose another name, or pass --force "
                              "to overwrite it")


def cmd_protocol_identify(args: argparse.Namespace) -> int:
    """Write the identification protocol's schedule CSV."""
    from hapc_drake.identification.protocol import (
        FATIGUE,
        RECOVERY,
        ProtocolSpec,
        blocks,
        make_schedule,
        write_schedule,
    )

    spec = ProtocolSpec(saturation_us=args.saturation_us, max_us=args.max_us,
                        step_us=args.step_us, rate_hz=args.rate_hz)
    try:
        spec.check()
    except ValueError as err:
        raise UsageError(str(err)) from None
    _refuse_existing(args.out, args.force, "--out", confined=True)
    schedule = make_schedule(spec)
    write_schedule(schedule, args.out)
    parts = blocks(spec)
    steps = [w for name, _, w in parts if name not in (FATIGUE, RECOVERY) and w > 0]
    probes = [w for name, _, w in parts if name == RECOVERY and w > 0]
    print(f"wrote {args.out} ({len(schedule.time_s)} rows at {spec.rate_hz:g} Hz, "
          f"{schedule.duration_s:.0f} s = {schedule.duration_s / 60:.1f} min):")
    print(f"  {spec.baseline_s:g} s rest, then staircase {steps[0]:g}-{steps[-1]:g} µs in "
          f"{spec.step_us:g} µs steps ({len(steps)} steps, {spec.step_on_s:g} s on, "
          f"{spec.step_rest_s:g} s rest)")
    print(f"  fatigue test {spec.fatigue_s:g} s at {spec.saturation_us:g} µs")
    print(f"  recovery test {spec.recovery_s:g} s: {len(probes)} probes of {spec.probe_on_s:g} s "
          f"at {spec.saturation_us:g} µs, each after {spec.probe_rest_s:g} s rest")
    print("columns: time (s), pulse_width (µs, held until the next row; 0 = off), segment. "
          "Record the force (N) beside them: time,pulse_width,force (see README).")
    return 0


def _synthetic(args: argparse.Namespace) -> int:
    """Write a synthetic recording of --muscle from a subject file's parameters."""
    from hapc_drake.config.data_files import resolve_subject
    from hapc_drake.config.subject import load_subject
    from hapc_drake.identification.recording import read_recording, write_recording
    from hapc_drake.identification.synthetic import synthetic_recording

    if args.truth is not None:
        if args.subject is not None:
            raise UsageError("--truth and --subject: give one source of parameters, not both")
        from hapc_drake.config.scenario import load_scenario

        loaded = load_scenario(args.truth)
        source = f"the true muscles of scenario {loaded.scenario.name} ({loaded.scenario_file})"
        if args.muscle not in loaded.scenario.channels:
            raise UsageError(f"--muscle {args.muscle}: not a channel of {loaded.scenario_file}; "
                             f"one of {loaded.scenario.channels}")
        m = loaded.true_muscle(args.muscle)
    else:
        source = resolve_subject(str(args.subject) if args.subject else "pilot")
        subject = load_subject(source)
        if args.muscle not in subject.muscles:
            raise UsageError(f"--muscle {args.muscle}: not in {source}; one of "
                             f"{sorted(subject.muscles)}")
        m = subject.muscles[args.muscle]
    _refuse_existing(args.recording, args.force, "RECORDING")
    schedule = read_recording(args.schedule, require_force=False) if args.schedule else None
    if schedule is not None and schedule.pulse_width_us.max() > PW:
        raise UsageError(f"--schedule {args.schedule}: pulse widths up to "
                         f"{schedule.pulse_width_us.max():g} µs; the stimulation ceiling is "
                         f"{PW:g} µs")
    rec = synthetic_recording(m, f_max_n=args.f_max_n, noise_n=args.noise_n, seed=args.seed,
                              schedule=schedule, offset_n=args.offset_n,
                              stim_frequency_hz=args.stim_frequency_hz)
    args.recording.parent.mkdir(parents=True, exist_ok=True)
    write_recording(rec, args.recording)
    true = ", ".join(f"{k} {getattr(m, k):g}" for k in ("u_thr_us", "u_sat_us", "t_fat_s",
                     "t_rec_s", "t_rise_s", "t_fall_s", "t_e_s", "mu_min", "beta"))
    print(f"wrote the synthetic recording {args.recording} ({len(rec)} rows, "
          f"{rec.time_s[-1] - rec.time_s[0]:.0f} s) of {args.muscle} from {source}:")
    print(f"  {true}; F_max {args.f_max_n:g} N, offset {args.offset_n:g} N, noise σ "
          f"{args.noise_n:g} N, seed {args.seed}")
    return 0


def cmd_identify(args: argparse.Namespace) -> int:
    """Fit a recording and write the subject file, the figure and the JSON report."""
    if args.synthetic:
        return _synthetic(args)
    if args.truth is not None:
        raise UsageError("--truth makes a synthetic recording: add --synthetic")
    from hapc_drake.config.subject import load_subject, validate_muscle
    from hapc_drake.config.typed_yaml import Checker, ConfigError
    from hapc_drake.identification.fit import fit_problems, fit_recording
    from hapc_drake.identification.model import muscle_from
    from hapc_drake.identification.plots import figure_fit
    from hapc_drake.identification.recording import read_recording
    from hapc_drake.identification.report import describe_recording, table, write_summary
    from hapc_drake.identification.subject_update import backup_path, base_entry, update_subject

    subject_file = args.subject or args.recording.parent / "subject.yaml"
    if subject_file.suffix not in (".yaml", ".yml"):
        raise UsageError(f"--subject {subject_file}: must be a .yaml (or .yml) file path")
    stem = args.recording.with_suffix("")
    figure = args.figure or stem.with_name(stem.name + ".fit.png")
    report = stem.with_name(stem.name + ".fit.json")
    # Every output is checked before the fit, not after it (a read-only or symlinked subject
    # file included: update_subject writes through a link to the file it names).
    outputs = [(subject_file, "--subject"), (figure, "--figure"), (report, "report file")]
    if subject_file.exists():
        outputs.append((backup_path(subject_file), "backup of --subject"))
    for path, option in outputs:
        check_out_file(path, option)
    base, source = base_entry(args.muscle, subject_file)  # checks file and channel first
    rec = read_recording(args.recording)
    prior = {n: getattr(base, n) for n in ("t_rise_s", "t_fall_s", "t_e_s", "t_fat_s",
                                           "t_rec_s", "mu_min", "beta")}
    beta_source = f"from {source}"
    if args.beta is not None:
        prior["beta"], beta_source = args.beta, "from --beta"
    print(f"fitting {args.muscle}; starting values and beta {beta_source}")
    result = fit_recording(rec, prior, beta_source, args.stim_frequency_hz, args.starts,
                           args.seed)
    print(describe_recording(result))
    s = result.staircase
    print(f"staircase: u_thr ≈ {s.u_thr_us:.0f} µs, u_sat ≈ {s.u_sat_us:.0f} µs (clipped-linear "
          f"fit of the step plateaus; refined below within ±{s.step_us:g} µs)")
    print(f"fit: {len(result.starts)} starts, {result.wall_s:.1f} s; RMS residual "
          f"{result.rms_n:.3g} N (sensor noise {result.noise_n:.3g} N), R² {result.r2:.5f}")
    print(table(result))
    for w in result.warnings:
        print(f"warning: {w}")
    print("SEs are from the Jacobian at the optimum, assuming white noise; F_max and offset_n "
          "are the force sensor's scale and zero (reported, not written to the subject file)")
    muscle = muscle_from(result.theta, base)
    problems = fit_problems(result)
    try:
        validate_muscle(muscle, Checker(subject_file, f"muscles.{args.muscle}"))
    except ConfigError as err:
        problems.append(f"the fitted values are out of range: {err.field} {err.problem}")
    if problems:
        figure_fit(result, figure, title=f"{args.muscle} from {args.recording.name}: NOT USED "
                   f"({problems[0]})")
        raise CommandError(f"{args.recording}: the fit of {args.muscle} is not fit to use: "
                           f"{'; '.join(problems)}. {subject_file} was not changed; the fit is "
                           f"drawn in {figure}")
    with while_doing(f"hapc identify: writing {subject_file}, {figure} and {report}"):
        update = update_subject(subject_file, args.muscle, muscle,
                                note=f"from {quoted_name(args.recording.name)}")
        figure_fit(result, figure, title=f"{args.muscle} from {args.recording.name}: RMS "
                   f"residual {result.rms_n:.3g} N (noise {result.noise_n:.3g} N), R² "
                   f"{result.r2:.4f}")
        write_summary(result, args.muscle, report, subject_file=str(update.file),
                      backup=str(update.backup) if update.backup else None)
    where = f" (backup of the old file: {update.backup})" if update.backup else " (new file)"
    print(f"wrote muscles.{args.muscle} into {update.file}{where}")
    if update.backup is None:
        others = [m for m in load_subject(update.file).muscles if m != args.muscle]
        print(f"  its other muscles ({', '.join(others)}) are the bundled pilot's until "
              "identified: every bundled scenario runs with it")
    print(f"figure: {figure}")
    print(f"report: {report}")
    return 0


def add_command(sub: argparse._SubParsersAction) -> None:
    """Add `protocol identify` and `identify` to the `hapc` parser's subcommands."""
    proto = sub.add_parser("protocol", help="write a stimulation protocol's schedule",
                           description="Write the stimulation schedule of a protocol as CSV.")
    kinds = proto.add_subparsers(dest="protocol", required=True)
    p = kinds.add_parser(
        "identify", help="the fatigue-model identification protocol (paper §III-C)",
        description="Write the §III-C identification schedule: a recruitment staircase "
        "(50 µs steps up to 800 µs, 4 s on, 20 s rest), a 180 s fatigue test at the "
        "saturation pulse width and a 2-minute recovery test (1 s probes after 10 s rest), "
        "as CSV rows time (s), pulse_width (µs), segment at --rate-hz.")
    p.add_argument("--out", type=Path, default=Path("identify_protocol.csv"),
                   help="schedule file to write (default: identify_protocol.csv)")
    p.add_argument("--force", action="store_true", help="overwrite --out if it exists")
    p.add_argument("--saturation-us", type=number(20.0, PW, "µs (the stimulation ceiling)"),
                   default=800.0,
                   help="pulse width of the fatigue test and recovery probes (default 800 µs, "
                   "the staircase's top; set it to the u_sat the staircase showed to follow "
                   "the paper exactly)")
    p.add_argument("--max-us", type=number(20.0, PW, "µs (the stimulation ceiling)"),
                   default=800.0, help="last staircase step (µs)")
    p.add_argument("--step-us", type=number(1.0, 500.0, "µs"), default=50.0,
                   help="staircase increment (µs)")
    p.add_argument("--rate-hz", type=number(10.0, 1000.0, "Hz"), default=100.0,
                   help="rows per second (100)")
    p.set_defaults(run=cmd_protocol_identify)

    ident = sub.add_parser(
        "identify", help="fit a muscle's fatigue model to an isometric FES recording",
        description="Fit u_thr, u_sat (staircase), T_rise, T_fall, T_e, T_fat, T_rec, mu_min "
        "(whole protocol; beta held: it is not identifiable at one frequency) to RECORDING "
        "(CSV: time s, pulse_width µs, force N) and write them into the subject file "
        "(created if absent; other muscles kept; the old file backed up), with a PNG of "
        "measured vs fitted force and a JSON report beside the recording. With --synthetic, "
        "write RECORDING instead: the protocol simulated with --subject's parameters "
        "(default: the bundled pilot, Table I) plus noise.")
    ident.add_argument("recording", type=Path, help="recording CSV (written with --synthetic)")
    ident.add_argument("--muscle", required=True,
                       help="stimulation channel, e.g. quadriceps_r (<muscle>_<r|l>)")
    ident.add_argument("--subject", type=Path, default=None,
                       help="subject YAML to update (default: subject.yaml beside the "
                       "recording); with --synthetic, the subject (file or bundled name) "
                       "whose parameters make the recording (default: pilot)")
    ident.add_argument("--beta", type=number(0.0, 1.0), default=None,
                       help="value beta is held at (default: the subject file's entry, else "
                       "the pilot's Table I value for the channel)")
    ident.add_argument("--stim-frequency-hz", type=number(1.0, 99.0, "Hz"), default=25.0,
                       help="stimulation frequency of the recording (default 25 Hz)")
    ident.add_argument("--starts", type=number(1, 64, integer=True), default=4,
                       help="multi-start count (default 4)")
    ident.add_argument("--seed", type=number(0, 2**31 - 1, integer=True), default=0,
                       help="seed of the random starts (and of the noise with --synthetic)")
    ident.add_argument("--figure", type=Path, default=None,
                       help="fit figure (default: RECORDING with .fit.png)")
    synth = ident.add_argument_group("synthetic recordings (--synthetic)")
    synth.add_argument("--synthetic", action="store_true",
                       help="write a synthetic RECORDING instead of fitting one")
    synth.add_argument("--truth", default=None, metavar="SCENARIO",
                       help="make the recording from a scenario's simulated subject's true "
                       "muscle (subject file + true_muscle_overrides), e.g. model_mismatch")
    synth.add_argument("--f-max-n", type=number(0.0, 10000.0, "N", low_open=True), default=400.0,
                       help="force at full activation, rested (N; default 400)")
    synth.add_argument("--noise-n", type=number(0.0, 1000.0, "N"), default=5.0,
                       help="standard deviation of the sensor noise (N; default 5)")
    synth.add_argument("--offset-n", type=number(-1000.0, 1000.0, "N"), default=0.0,
                       help="sensor offset (N)")
    synth.add_argument("--schedule", type=Path, default=None,
                       help="schedule CSV to play (default: `hapc protocol identify`'s)")
    synth.add_argument("--force", action="store_true", help="overwrite RECORDING if it exists")
    ident.set_defaults(run=cmd_identify)
