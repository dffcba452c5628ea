"""A comparison's outcome from its variants' summaries: the table normalised to HAPC, the HPC →
HAPC changes beside the paper's, and the files `hapc compare` writes of them."""

from pathlib import Path

from hapc_drake.config.scenario import LoadedScenario


def comparison_tables(loaded: LoadedScenario,
                      summaries: dict[str, dict]) -> tuple[list[dict], list[dict] | None]:
    """The normalised table and, when HAPC and HPC both ran, the HPC → HAPC changes."""
    from hapc_drake.comparison.tables import hpc_to_hapc_changes, joint_muscles, normalised_table

    s = loaded.scenario
    by_joint = joint_muscles(s.channels, loaded.subject.muscles)
    table = normalised_table(summaries, by_joint)
    changes = (hpc_to_hapc_changes(summaries, by_joint, s.reported_changes_percent)
               if {"HAPC", "HPC"} <= set(summaries) else None)
    return table, changes


def write_comparison_files(out: Path, loaded: LoadedScenario, table: list[dict],
                           changes: list[dict] | None) -> None:
    """comparison.md, .csv, .json and comparison.png."""
    from hapc_drake.comparison.plots import figure_comparison
    from hapc_drake.comparison.tables import write_comparison

    write_comparison(out, table, changes, loaded.scenario.name)
    figure_comparison(table, out / "comparison.png", comparison_title(loaded))


def comparison_title(loaded: LoadedScenario) -> str:
    """comparison.png's title."""
    return f"{loaded.scenario.name}: variants normalised to HAPC"
