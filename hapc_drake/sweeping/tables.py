"""cases.csv: one row per case — its swept values, seed and variant, then the metrics under the
names summary.json uses (whole run overall, per behaviour, per joint, per muscle), and its
status — so a sweep's results are one table to read, plot or load into pandas; and read back."""

import csv
from pathlib import Path

OVERALL = ("rms_tracking_error_deg", "rms_exo_torque_nm", "rms_stimulation_us", "mean_fatigue",
           "mean_true_fatigue", "rms_fitness_error")
PER_JOINT = ("rms_tracking_error_deg", "rms_exo_torque_nm")
PER_MUSCLE = ("rms_stimulation_us", "mean_fatigue")


def metric_columns(summary: dict) -> list[str]:
    """The metric column names of a case, from one summary (every case of a sweep has the
    same behaviours, joints and channels)."""
    whole = summary["whole_run"]
    columns = [m for m in OVERALL if m in whole["overall"]]
    for behaviour, block in summary["behaviours"].items():
        if block is not None:
            columns += [f"{behaviour}.{m}" for m in OVERALL if m in block["overall"]]
    for metric in PER_JOINT:
        columns += [f"{joint}.{metric}" for joint in whole[metric]]
    for metric in PER_MUSCLE:
        columns += [f"{muscle}.{metric}" for muscle in whole[metric]]
    return columns


def metric_values(summary: dict) -> dict[str, float]:
    """A case's metrics by column name (see `metric_columns`)."""
    whole = summary["whole_run"]
    values = {m: whole["overall"][m] for m in OVERALL if m in whole["overall"]}
    for behaviour, block in summary["behaviours"].items():
        if block is not None:
            values.update({f"{behaviour}.{m}": block["overall"][m] for m in OVERALL
                           if m in block["overall"]})
    for metric in PER_JOINT + PER_MUSCLE:
        values.update({f"{name}.{metric}": v for name, v in whole[metric].items()})
    return values


def cases_table(paths: list[str], rows: list[dict]) -> tuple[list[str], list[list]]:
    """The header and lines of cases.csv from rows holding `case`, each swept path, `seed`,
    `variant`, the metrics (for the cases that ran), `status` and `error`; a metric a case
    lacks, a seed or variant not swept are None."""
    metrics: list[str] = []
    for row in rows:
        for name in row.get("metrics", {}):
            if name not in metrics:
                metrics.append(name)
    header = ["case", *paths, "seed", "variant", *metrics, "status", "error"]
    lines = [[row["case"], *(row["values"][p] for p in paths), row["seed"], row["variant"],
              *(row.get("metrics", {}).get(m) for m in metrics), row["status"],
              row.get("error", "")] for row in rows]
    return header, lines


def write_cases_csv(path: Path, paths: list[str], rows: list[dict]) -> None:
    """cases.csv (see `cases_table`; the swept values and seeds as they are, the metrics to 6
    significant digits, None empty); written whole to a temporary file, then moved."""
    header, lines = cases_table(paths, rows)
    metrics = slice(len(paths) + 3, len(header) - 2)
    partial = path.with_name(path.name + ".partial")
    with partial.open("w", newline="", encoding="utf-8") as f:
        writer = csv.writer(f)
        writer.writerow(header)
        for line in lines:
            line[metrics] = [_cell(v) for v in line[metrics]]
            writer.writerow(["" if v is None else v for v in line])
    partial.replace(path)


def _cell(value: float | None) -> str:
    return "" if value is None else f"{value:.6g}"


def _number(text: str) -> float | None:
    """A cell as a float; None if empty or not a number."""
    try:
        return float(text)
    except ValueError:
        return None


def read_cases_csv(path: Path) -> tuple[list[str], list[dict]]:
    """The swept paths and the rows of a cases.csv (as `write_cases_csv` takes them: values,
    seed, variant, the metrics of the cases that ran, status, error), by column name. Raises
    ValueError naming the file and the columns it lacks."""
    with path.open(newline="", encoding="utf-8") as f:
        reader = csv.reader(f)
        header = next(reader, [])
        lines = [line for line in reader if len(line) == len(header)]
    lacking = [c for c in ("case", "seed", "variant", "status") if c not in header]
    if lacking:
        raise ValueError(f"{path}: no column {', '.join(lacking)}")
    col = {name: i for i, name in enumerate(header)}
    paths = header[col["case"] + 1:col["seed"]]
    metrics = [m for m in header[col["variant"] + 1:col["status"]] if m != "error"]
    rows = []
    for line in lines:
        seed = _number(line[col["seed"]])
        row = {"case": line[col["case"]], "values": {p: _number(line[col[p]]) for p in paths},
               "seed": None if seed is None else int(seed),
               "variant": line[col["variant"]] or None, "status": line[col["status"]],
               "error": line[col["error"]] if "error" in col else ""}
        if row["status"] == "ok" and None in row["values"].values():
            row["status"] = "unreadable"  # a swept value that is not a number: not plotted
        if row["status"] == "ok":
            row["metrics"] = {m: v for m in metrics if (v := _number(line[col[m]])) is not None}
        rows.append(row)
    return paths, rows
