"""What `hapc plot` redraws of a comparison's folder (hapc compare): comparison.png from
comparison.json (else .csv), with a note where it cannot be, and each variant's run folder. The
kind is declared in comparison.command (COMPARISON_FOLDER) and handed to `hapc plot` by the
command line; results.replot draws the variants' run folders."""

import math
from pathlib import Path

from hapc_drake.comparison.plots import COMPARISON_KEYS, figure_comparison
from hapc_drake.comparison.tables import read_comparison
from hapc_drake.results.folder_kinds import FolderFigures
from hapc_drake.results.replot import run_folder
from hapc_drake.results.ticks_csv import TICKS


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
