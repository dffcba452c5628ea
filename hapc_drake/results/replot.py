"""What `hapc plot` redraws: a results folder's kind recognised from its files, and its figures
drawn again from its data files (never the simulation) by the functions that drew them, with a
note for each figure that cannot be. The kind here is a run's (`hapc simulate`, a compare
variant, a sweep's kept case) or a rig session's; a comparison with its variants and a sweep
with its kept cases are their own concerns' (comparison.replot, sweeping.replot; declared as
results.folder_kinds.FolderKind in their command modules) and handed in by the command line."""

from collections.abc import Callable, Sequence
from pathlib import Path

from matplotlib.figure import Figure

from hapc_drake.results.folder_kinds import (
    Draw,
    FolderFigures,
    FolderKind,
    NotResultsFolderError,
)
from hapc_drake.results.folder_labels import folder_labels, json_text, read_mapping
from hapc_drake.results.plots import RunLabels, run_figures, save
from hapc_drake.results.session_figure import FIGURE as SESSION_FIGURE
from hapc_drake.results.session_figure import draw_session_figure
from hapc_drake.results.ticks import Ticks
from hapc_drake.results.ticks_csv import TICKS, is_rig_session, read_header, ticks_from_csv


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


# A run's (hapc simulate, a compare variant, a sweep's kept case) or a rig session's folder: the
# kind results itself writes; the others are declared by the concerns that write them.
RUN = FolderKind((TICKS,), "a run or rig session", run_folder)


def folder_figures(folder: Path, kinds: Sequence[FolderKind] = ()) -> FolderFigures:
    """The figures of the results folder `folder`, by its kind: ticks.csv (a run or rig
    session), else the first of `kinds` (those of the concerns above results, handed in by the
    command line: comparison.json/.csv for hapc compare, cases.csv/sweep.yaml for hapc sweep)
    whose files it holds. Raises NotResultsFolderError if it holds none of them."""
    known = (RUN, *kinds)
    for kind in known:
        if kind.marks(folder):
            return kind.figures(folder, Path("."))
    raise NotResultsFolderError(f"{folder}: not a results folder: it has no "
                                + ", ".join(kind.said() for kind in known))
