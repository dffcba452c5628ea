"""What `hapc plot` redraws of a sweep's folder (hapc sweep): the sweep's figures from cases.csv
(findings.png for a findings sweep), with a note for each that cannot be, and each kept case's
run folder. The kind is declared in sweeping.command (SWEEP_FOLDER) and handed to `hapc plot` by
the command line; results.replot draws the kept cases' run folders."""

from pathlib import Path

from hapc_drake.results.folder_kinds import FolderFigures
from hapc_drake.results.folder_labels import read_mapping, yaml_text
from hapc_drake.results.replot import run_folder
from hapc_drake.results.ticks_csv import TICKS
from hapc_drake.sweeping.analysis import findings_robustness
from hapc_drake.sweeping.plots import HEADLINE, figure_findings, write_sweep_figures
from hapc_drake.sweeping.tables import read_cases_csv


def sweep_folder(folder: Path, where: Path) -> FolderFigures:
    """The sweep's figures from cases.csv (findings.png for a findings sweep), and each kept
    case's run folder (cases/<case>/results)."""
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
