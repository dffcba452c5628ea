"""What `hapc plot` redraws: a results folder's kind recognised from its files, and its figures
drawn again from its data files (never the simulation) by the functions that drew them — a run
(`hapc simulate`, a compare variant, a sweep's kept case) or a rig session, a comparison with
its variants, a sweep with its kept cases — with a note for each figure that cannot be."""

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from matplotlib.figure import Figure

from hapc_drake.results.folder_labels import folder_labels, json_text, read_mapping, yaml_text
from hapc_drake.results.plots import (
    COMPARISON_KEYS,
    RunLabels,
    figure_comparison,
    run_figures,
    save,
)
from hapc_drake.results.session_figure import FIGURE as SESSION_FIGURE
from hapc_drake.results.session_figure import draw_session_figure
from hapc_drake.results.ticks import Ticks
from hapc_drake.results.ticks_csv import TICKS, is_rig_session, read_header, ticks_from_csv

Draw = Callable[[Path], list[Path]]  # draws into a folder, returns the files drawn


class NotResultsFolderError(ValueError):
    """A folder holding none of the files a results folder is recognised by."""


@dataclass
class FolderFigures:
    """The figures of one results folder that can be drawn (by name), the notes on those that
    cannot, and its sub-folders' (a comparison's variants, a sweep's kept cases)."""

    folder: Path
    kind: str
    where: Path  # this folder's place below the top folder (`.` for the top)
    draws: list[tuple[tuple[str, ...], Draw]] = field(default_factory=list)  # files, how
    notes: list[str] = field(default_factory=list)
    parts: list["FolderFigures"] = field(default_factory=list)

    def all(self) -> list["FolderFigures"]:
        """This folder and every folder below it, in drawing order."""
        return [self, *(f for part in self.parts for f in part.all())]


def _run_draw(draw: Callable[[Ticks, RunLabels], Figure], ticks: Ticks, labels: RunLabels,
              name: str) -> Draw:
    def into(out: Path) -> list[Path]:
        return [save(draw(ticks, labels), out / name)]
    return into


def run_folder(folder: Path, where: Path) -> FolderFigures:
    """A run's or a rig session's figures, from ticks.csv (+ cycles.csv, summary.json) and
    its scenario.yaml read leniently."""
    header = read_header(folder / TICKS)
    kind = "rig session" if is_rig_session(header) else "run"
    labels, notes = folder_labels(folder, header)
    found = FolderFigures(folder, f"{kind} {labels.name} ({labels.variant})", where, notes=notes)
    try:
        read = ticks_from_csv(folder, list(labels.channels))
    except ValueError as err:
        found.notes.append(str(err))
        return found
    if len(read.ticks.time) < 2:
        found.notes.append(f"{folder / TICKS}: a single tick, nothing to draw")
        return found
    if "time" in read.missing:  # no time, or no finite one (a column of NaN): no axis at all
        found.notes.append(f"{folder / TICKS}: nothing to draw: {read.missing['time'][0]}")
        return found
    drawable, notes = run_figures(labels, read.missing)
    found.notes += notes
    found.draws = [((name,), _run_draw(draw, read.ticks, labels, name))
                   for name, draw in drawable]
    if kind == "rig session":
        found.draws += _session_draw(folder, list(labels.channels), found.notes)
    return found


def _session_draw(folder: Path, channels: list[str], notes: list[str]) -> list:
    """rig_session.png's draw, with the thresholds the session's summary.json recorded."""
    summary, unread = read_mapping(folder / "summary.json", json_text)
    rig = summary.get("rig") if isinstance(summary.get("rig"), dict) else {}
    try:
        late_after = float(rig["timing"]["late_after_ms"])
        allowed = float(rig["lateness"]["exo_link"]["limit_ms"]) - 1e3 / float(
            rig["timing"]["rate_hz"])
    except (KeyError, TypeError, ValueError, ZeroDivisionError):
        notes.append(f"{SESSION_FIGURE} not drawn: {unread or 'summary.json'} lacks the "
                     "session's lateness thresholds (rig.timing, rig.lateness)")
        return []

    def into(out: Path) -> list[Path]:
        drawn = draw_session_figure(folder, channels, late_after, allowed, out)
        return [drawn] if drawn is not None else []
    return [((SESSION_FIGURE,), into)]


def _comparison_rows_ok(table: list[dict]) -> bool:
    """Whether every row holds what comparison.png draws: a variant name, the normalised
    metrics (numbers, or None where HAPC's is 0) and their sum."""
    def number(v) -> bool:
        return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)
    return all(isinstance(row.get("variant"), str) and number(row.get("sum_norm"))
               and all(k in row and (row[k] is None or number(row[k]))
                       for k in COMPARISON_KEYS[1:-1]) for row in table)


def _is_name(value) -> bool:
    """Whether `value` is a plain file name (a variant's folder in the comparison's)."""
    return isinstance(value, str) and value not in ("", ".", "..") and Path(value).name == value


def comparison_folder(folder: Path, where: Path) -> FolderFigures:
    """comparison.png from comparison.json (else .csv), and each variant's run folder."""
    from hapc_drake.comparison.tables import read_comparison

    found = FolderFigures(folder, "comparison", where)
    try:
        name, table, source = read_comparison(folder)
        found.kind = f"comparison {name or folder.name}"
    except ValueError as err:
        found.notes.append(f"comparison.png not drawn: {err}")
        table = []
    if table and _comparison_rows_ok(table):
        title = f"{name or folder.name}: variants normalised to HAPC"

        def draw(out: Path) -> list[Path]:
            figure_comparison(table, out / "comparison.png", title)
            return [out / "comparison.png"]
        found.draws.append((("comparison.png",), draw))
    elif table:
        found.notes.append(f"comparison.png not drawn: a row of {source} lacks one of "
                           f"{', '.join(COMPARISON_KEYS)} (or it is not a number)")
    listed = [v for r in table if _is_name(v := r.get("variant"))]  # a folder in this one
    variants = listed or sorted(p.name for p in folder.iterdir() if (p / TICKS).is_file())
    for variant in variants:
        if (folder / variant / TICKS).is_file():
            found.parts.append(run_folder(folder / variant, where / variant))
        else:
            found.notes.append(f"variant {variant}: no {variant}/{TICKS}, its figures not drawn")
    return found


def sweep_folder(folder: Path, where: Path) -> FolderFigures:
    """The sweep's figures from cases.csv (findings.png for a findings sweep), and each kept
    case's run folder (cases/<case>/results)."""
    from hapc_drake.sweeping.analysis import findings_robustness
    from hapc_drake.sweeping.plots import HEADLINE, figure_findings, write_sweep_figures
    from hapc_drake.sweeping.tables import read_cases_csv

    spec, _ = read_mapping(folder / "sweep.yaml", yaml_text)
    name = spec.get("name") if isinstance(spec.get("name"), str) else folder.name
    found = FolderFigures(folder, f"sweep {name}", where)
    paths, rows = [], []
    if not (folder / "cases.csv").is_file():
        found.notes.append("no sweep figure drawn: no cases.csv (the sweep has not finished)")
    else:
        try:
            paths, rows = read_cases_csv(folder / "cases.csv")
        except (OSError, UnicodeDecodeError, ValueError) as err:
            found.notes.append(f"no sweep figure drawn: {err}")
    ok = [r for r in rows if r["status"] == "ok"]
    if (folder / "cases.csv").is_file() and not rows:
        found.notes.append("no sweep figure drawn: cases.csv holds no case")
    elif rows and not paths:
        found.notes.append("no sweep figure drawn: cases.csv has no swept parameter")
    elif rows and not ok:
        found.notes.append("no sweep figure drawn: no case of cases.csv ran")
    elif ok:
        drawn = [m for m in HEADLINE if all(m in r["metrics"] for r in ok)]
        found.notes += [f"sweep_{m}.png not drawn: cases.csv lacks {m} (of some case)"
                        for m in HEADLINE if m not in drawn]
        if drawn:
            found.draws.append((tuple(f"sweep_{m}.png" for m in drawn),
                                lambda out: write_sweep_figures(out, name, paths, rows)))
    analysis = spec.get("analysis") or ("findings" if (folder / "findings.json").is_file()
                                        else None)
    if analysis == "findings" and ok:
        result = findings_robustness(rows, paths) if len(paths) == 2 else None
        if result is None or not result.patients:
            found.notes.append("findings.png not drawn: it needs two swept parameters and "
                               "cases with all four variants (HAPC, HPC, EPC, FPC)")
        else:
            def findings(out: Path) -> list[Path]:
                figure_findings(out / "findings.png", paths, result)
                return [out / "findings.png"]
            found.draws.append((("findings.png",), findings))
    for case in sorted((folder / "cases").glob(f"*/results/{TICKS}")):
        found.parts.append(run_folder(case.parent, where / case.parent.relative_to(folder)))
    return found


def folder_figures(folder: Path) -> FolderFigures:
    """The figures of the results folder `folder`, by its kind: ticks.csv (a run or rig
    session), comparison.json/.csv (hapc compare), cases.csv/sweep.yaml (hapc sweep).
    Raises NotResultsFolderError if it has none of these."""
    here = Path(".")
    if (folder / TICKS).is_file():
        return run_folder(folder, here)
    if any((folder / f).is_file() for f in ("comparison.json", "comparison.csv")):
        return comparison_folder(folder, here)
    if any((folder / f).is_file() for f in ("cases.csv", "sweep.yaml")):
        return sweep_folder(folder, here)
    raise NotResultsFolderError(
        f"{folder}: not a results folder: it has no {TICKS} (a run or rig session), "
        "comparison.json or comparison.csv (hapc compare), cases.csv or sweep.yaml (hapc sweep)")
