"""`hapc sweep SPEC`: every case of a sweep file on Dask (a LocalCluster here, or a running
scheduler), each case's summary in DIR/cases/<case>/, one cases.csv, and the figures."""

import argparse
import json
import os
import sys
import time
from pathlib import Path

from hapc_drake.cli.common import (
    ProgressLine,
    UsageError,
    claim_out,
    confined_paths,
    mark_complete,
    reclaim_out,
    results_folder_arguments,
    while_doing,
)
from hapc_drake.cli.numbers import number
from hapc_drake.results.folder_kinds import FolderFigures, FolderKind


class SweepProgress:
    """Cases done and failed with an ETA, on a `ProgressLine`."""

    def __init__(self, total: int, quiet: bool, stream=sys.stderr):
        self.total, self.line = total, ProgressLine(stream, quiet)
        self.done = self.failed = 0
        self.started = time.perf_counter()

    def update(self, ok: bool) -> None:
        """One more case finished (ok or failed)."""
        self.done += 1
        self.failed += 0 if ok else 1
        elapsed = time.perf_counter() - self.started
        eta = elapsed / self.done * (self.total - self.done)
        self.line.show(self.done / self.total, f"cases {self.done}/{self.total} done, "
                       f"{self.failed} failed, {elapsed:5.0f} s, ETA {eta:4.0f} s")


def report_analysis(out: Path, sweep, rows: list[dict], say=print) -> list[Path]:
    """The spec's `analysis` (findings, personalise), written to JSON and said (`say`: a line
    at a time); its figures."""
    from hapc_drake.sweeping import analysis
    from hapc_drake.sweeping.plots import figure_findings

    kind = sweep.spec.analysis
    if kind == "findings":
        result = analysis.findings_robustness(rows, sweep.paths)
        (out / "findings.json").write_text(json.dumps(
            {"patients": result.patients, "share": result.share,
             "findings": analysis.FINDINGS}, indent=2) + "\n")
        say(f"the paper's findings over {result.patients} patients (grid × seeds):")
        for key, text in analysis.FINDINGS.items():
            say(f"  {100 * result.share[key]:5.1f} %  {text}")
        figure = out / "findings.png"
        figure_findings(figure, sweep.paths, result)
        return [figure] if figure.is_file() else []
    if kind == "personalise":
        default = {p: sweep.base_value(p) for p in sweep.paths}
        chosen = analysis.personalise(rows, sweep.paths, default)
        if chosen is None:
            say("personalise: the default setting is not among the cases; nothing to compare")
            return []
        (out / "personalised.json").write_text(json.dumps(
            {"choice": chosen.choice, "default": chosen.default, "cost_sum": chosen.cost,
             "chosen_metrics": chosen.chosen_metrics, "default_metrics": chosen.default_metrics,
             "candidates": chosen.candidates}, indent=2) + "\n")
        d, c = chosen.default_metrics, chosen.chosen_metrics
        say(f"lowest normalised cost sum {chosen.cost:.3f} (default 4) among "
              f"{chosen.candidates} settings with a tracking error ≤ the default's "
              f"{d[analysis.COSTS[0]]:.3f}°:")
        for m in analysis.COSTS:
            say(f"  {m}: {c[m]:.4g} (default {d[m]:.4g}, {100 * (c[m] / d[m] - 1):+.1f} %)"
                  if d[m] else f"  {m}: {c[m]:.4g} (default 0)")
        say("paste into the scenario:\n" + analysis.scenario_snippet(chosen.choice))
    return []


def case_metrics(file: Path) -> dict[str, float]:
    """A finished case's metrics from its summary.json; a damaged one is refused in one line
    naming it (UsageError), with how to run the case again."""
    from hapc_drake.config.typed_yaml import short
    from hapc_drake.sweeping.tables import metric_values

    again = "delete it to run the case again with --resume"
    try:
        summary = json.loads(file.read_text(encoding="utf-8"))
    except UnicodeDecodeError:
        raise UsageError(f"{file}: not UTF-8 text; {again}") from None
    except json.JSONDecodeError as err:
        raise UsageError(f"{file}: not JSON ({err.msg} at line {err.lineno}); {again}") from None
    except OSError as err:
        raise UsageError(f"{file}: cannot read it ({err.strerror or err}); {again}") from None
    try:
        metrics = metric_values(summary)
    except (KeyError, TypeError, AttributeError) as err:
        raise UsageError(f"{file}: not a case summary: its metrics cannot be read "
                         f"({type(err).__name__}: {short(str(err))}); {again}") from None
    if not all(v is None or (isinstance(v, int | float) and not isinstance(v, bool))
               for v in metrics.values()):
        raise UsageError(f"{file}: not a case summary: a metric that is not a number; {again}")
    return metrics


def case_error(folder: Path) -> str:
    """The first line of a failed case's error.txt (what cases.csv says of it)."""
    file = folder / "error.txt"
    try:
        return file.read_text(encoding="utf-8", errors="replace").split("\n", 1)[0]
    except FileNotFoundError:
        return f"no summary.json and no error.txt in {folder} (the case's result was lost)"
    except OSError as err:
        return f"{file}: cannot read it ({err.strerror or err})"


CASE_FILES = ("summary.json", "error.txt", "scenario.yaml", "subject.yaml", "results")
SWEEP_FILES = ("cases.csv", "cases.csv.partial", "findings.json", "findings.png",
               "personalised.json")


def resumable(out: Path | None, resolved: str, sweep) -> Path:
    """An earlier run's folder of this sweep, checked before anything in it is written: its
    sweep.yaml (the manifest) there and the same spec, every finished case's summary.json
    readable, and no file or folder the sweep writes a symbolic link out of it (refused, in one
    line naming the file: UsageError)."""
    from hapc_drake.sweeping.plots import HEADLINE

    if out is None:
        raise UsageError("--resume needs --out DIR of an earlier run of this sweep (with its "
                         "sweep.yaml)")
    if not out.is_dir():
        what = "not a folder" if out.exists() else "no such folder"
        raise UsageError(f"--resume --out {out}: {what}; --resume needs --out DIR of an earlier "
                         "run of this sweep")
    manifest = out / "sweep.yaml"
    confined_paths(out, ("sweep.yaml",), "hapc sweep --resume: reading")
    if not manifest.is_file():
        what = "not a file" if manifest.exists() else "missing"
        raise UsageError(f"--resume: {manifest}: {what}; --resume needs --out DIR of an earlier "
                         "run of this sweep (with its sweep.yaml)")
    try:
        earlier = manifest.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise UsageError(f"--resume: {manifest}: not UTF-8 text (damaged?); it is not this "
                         "sweep's: choose a new --out") from None
    except OSError as err:
        raise UsageError(f"--resume: {manifest}: cannot read it ({err.strerror or err})") from None
    if earlier != resolved:
        raise UsageError(f"--resume: {manifest} is another sweep (or this one changed, or it "
                         "is damaged); resume only the same spec, or choose a new --out")
    doing = "hapc sweep --resume: writing"
    confined_paths(out, (*SWEEP_FILES, *(f"sweep_{m}.png" for m in HEADLINE)), doing)
    for case in sweep.cases:
        confined_paths(out, (Path("cases", case.id, name) for name in CASE_FILES), doing)
    for case in sweep.cases:  # a damaged summary is refused now, not after the cases ran
        if (out / "cases" / case.id / "summary.json").is_file():
            case_metrics(out / "cases" / case.id / "summary.json")
    return out


def record_case(folder: Path, result) -> None:
    """A finished case's summary.json, or its error.txt (the error, then the traceback)."""
    if result.summary is not None:
        (folder / "summary.json").write_text(json.dumps(result.summary, indent=2) + "\n")
        (folder / "error.txt").unlink(missing_ok=True)
    else:
        (folder / "error.txt").write_text(f"{result.error}\n\n"
                                          f"{result.wall_s.get('traceback', '')}")


def case_row(case, metrics: dict[str, float] | None = None, error: str = "") -> dict:
    """A case's row of cases.csv: its values, seed and variant, then its metrics (ok) or the
    first line of its error (failed)."""
    row = {"case": case.id, "values": case.values, "seed": case.seed, "variant": case.variant}
    if metrics is not None:
        row.update(status="ok", metrics=metrics)
    else:
        row.update(status="failed", error=error.split("\n", 1)[0])
    return row


def write_sweep_tables(out: Path, sweep, rows: list[dict], say=print) -> list[Path]:
    """cases.csv, the figures of each metric against each swept path, and the analysis; the
    figures written."""
    from hapc_drake.sweeping.plots import write_sweep_figures
    from hapc_drake.sweeping.tables import write_cases_csv

    with while_doing(f"hapc sweep: writing the tables and figures into {out}"):
        write_cases_csv(out / "cases.csv", sweep.paths, rows)
        figures = write_sweep_figures(out, sweep.spec.name, sweep.paths, rows)
        return figures + report_analysis(out, sweep, rows, say)


def _scheduler(text: str) -> str:
    """argparse's type for --scheduler (the check without importing the runner's Dask)."""
    from hapc_drake.sweeping.runner import scheduler_address

    try:
        return scheduler_address(text)
    except ValueError as err:
        raise argparse.ArgumentTypeError(str(err)) from None


def cmd_sweep(args: argparse.Namespace) -> int:
    """Check the whole sweep, run the cases still to run, write the tables and figures."""
    from hapc_drake.results.tables import write_inputs
    from hapc_drake.sweeping.runner import connect, run_cases
    from hapc_drake.sweeping.spec import load_sweep, resolved_spec_yaml

    sweep = load_sweep(args.spec)  # every case resolved and validated before anything runs
    resolved = resolved_spec_yaml(sweep)
    # a scheduler given is reached before anything is written
    cluster = connect(args.scheduler, args.workers) if args.scheduler else None
    name = sweep.spec.name
    if args.resume:
        out = resumable(args.out, resolved, sweep)
        with while_doing(f"hapc sweep --resume: claiming {out}"):
            out = reclaim_out(out, "hapc sweep")
    else:
        out = claim_out(args.out, f"{name}-sweep", args.force, "hapc sweep")
        with while_doing(f"hapc sweep: writing {out / 'sweep.yaml'}"):
            (out / "sweep.yaml").write_text(resolved, encoding="utf-8")
    cases_dir = out / "cases"
    todo = []
    with while_doing(f"hapc sweep: writing the cases' inputs into {cases_dir}"):
        for case in sweep.cases:
            folder = cases_dir / case.id
            if (folder / "summary.json").is_file():
                continue
            folder.mkdir(parents=True, exist_ok=True)
            write_inputs(folder, case.loaded, "hapc simulate")
            keep = str(folder / "results") if args.keep_results else None
            if keep is not None and os.path.lexists(keep):  # a case cut short last time: its
                # folder (or a link, itself: never its target) is moved aside
                Path(keep).rename(folder / f"results.old-{time.time_ns()}")
            todo.append((case.id, case.loaded, keep))
    progress = SweepProgress(len(todo), args.quiet)
    where = args.scheduler or "a local Dask cluster"
    if todo:
        cluster = cluster or connect(args.scheduler, args.workers)
        print(f"sweep {name} ({sweep.file}): {len(sweep.cases)} cases, {len(todo)} to run on "
              f"{where} with {cluster.workers} worker(s); results in {out}")
        overhead = []

        def record(result) -> None:
            record_case(cases_dir / result.case, result)
            if result.summary is not None:
                overhead.append(result.wall_s["case"] - result.wall_s["simulate"])
            progress.update(result.summary is not None)

        try:
            with while_doing(f"hapc sweep: recording the cases' results in {cases_dir}"):
                run_cases(cluster, todo, record, args.animation)
        except KeyboardInterrupt:
            print(f"hapc: interrupted: {progress.done} of {len(todo)} cases finished; the rest "
                  f"run with `hapc sweep {args.spec} --out {out} --resume`", file=sys.stderr)
            return 130
        finally:
            cluster.close()
        if overhead:
            overhead.sort()
            print(f"per-case overhead (build, first tick, summary; median): "
                  f"{overhead[len(overhead) // 2]:.2f} s")
    else:
        if cluster is not None:
            cluster.close()
        print(f"sweep {name}: all {len(sweep.cases)} cases already have a summary in {out}")
    rows = []
    for case in sweep.cases:
        folder = cases_dir / case.id
        if (folder / "summary.json").is_file():
            rows.append(case_row(case, case_metrics(folder / "summary.json")))
        else:
            rows.append(case_row(case, error=case_error(folder)))
    figures = write_sweep_tables(out, sweep, rows)
    mark_complete(out)
    failed = [r["case"] for r in rows if r["status"] != "ok"]
    print(f"wrote {out / 'cases.csv'} ({len(rows)} cases, {len(failed)} failed) and "
          f"{len(figures)} figure(s)")
    if failed:
        print(f"failed: {', '.join(failed[:10])}{' …' if len(failed) > 10 else ''} (each "
              "case's error.txt says why; rerun them with --resume)", file=sys.stderr)
        return 1
    return 0


def _sweep_figures(folder: Path, where: Path) -> FolderFigures:
    """A sweep folder's figures (sweeping.replot; deferred: matplotlib only to draw)."""
    from hapc_drake.sweeping.replot import sweep_folder

    return sweep_folder(folder, where)


# What `hapc plot` redraws of this command's folder (the command line hands it to hapc plot).
SWEEP_FOLDER = FolderKind(("cases.csv", "sweep.yaml"), "hapc sweep", _sweep_figures)


def add_command(sub: argparse._SubParsersAction) -> None:
    """Declare `hapc sweep` on the `hapc` parser."""
    sweep = sub.add_parser(
        "sweep", help="run a sweep of scenarios on Dask (a local cluster, or a scheduler)",
        description="Expand a sweep file (a base scenario, a grid over dotted scenario paths, "
        "random draws, seeds, variants) into cases, check every case, run them on Dask and "
        "write DIR/cases/<case>/summary.json, DIR/cases.csv and figures of each metric against "
        "each swept parameter. A case's numbers equal `hapc simulate "
        "DIR/cases/<case>/scenario.yaml`.")
    sweep.add_argument("spec", help="bundled sweep name (findings_robustness, "
                       "personalise_pilot) or a path to a sweep YAML file")
    results_folder_arguments(sweep, "results/<name>-sweep-<date-time>; with --resume, the "
                             "earlier run's folder")
    sweep.add_argument("--scheduler", default=None, metavar="ADDRESS", type=_scheduler,
                       help="a running Dask scheduler, e.g. tcp://10.0.0.5:8786 (default: a "
                       "LocalCluster on this machine); its workers need hapc-drake installed "
                       "and, with --keep-results, this folder on a shared filesystem")
    sweep.add_argument("--workers", type=number(1, 512, integer=True), default=None,
                       help="local worker processes (default: one per CPU; ignored with "
                       "--scheduler)")
    sweep.add_argument("--resume", action="store_true",
                       help="run only the cases of --out that have no summary yet")
    sweep.add_argument("--keep-results", action="store_true",
                       help="also write each case's whole results folder (ticks.csv, "
                       "figures, animation.html unless --no-animation)")
    sweep.set_defaults(run=cmd_sweep)
