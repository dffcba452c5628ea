"""Compare controller variants run on the same subject and behaviour: the paper's metrics per
variant normalised to HAPC = 1 (Fig. 4), and the HPC → HAPC changes per joint and leg (Fig. 6).
Pure functions over the runs' summaries, plus writers and a reader of the comparison files."""

import csv
import json
from pathlib import Path

import numpy as np

from hapc_drake.config.subject import MuscleParams, channel_side
from hapc_drake.ports import JOINT_NAMES, LEGS

REFERENCE = "HAPC"
METRICS = ("rms_tracking_error_deg", "rms_exo_torque_nm", "rms_stimulation_us", "mean_fatigue")
SHORT = {"rms_tracking_error_deg": "error", "rms_exo_torque_nm": "exo",
         "rms_stimulation_us": "stim", "mean_fatigue": "fatigue"}
MD_TITLE = "# Controller comparison: "  # comparison.md's first line, before the scenario name
LABEL = {"error": "tracking error", "exo": "robotic assistance", "stim": "FES", "fatigue":
         "muscle fatigue"}


def joint_muscles(channels: list[str], muscles: dict[str, MuscleParams]) -> dict[str, list[str]]:
    """The stimulated channels acting on each joint (JOINT_NAMES keys)."""
    return {j: [c for c in channels if f"{channel_side(c)}_{muscles[c].joint}" == j]
            for j in JOINT_NAMES}


def joint_metrics(run: dict, by_joint: dict[str, list[str]]) -> dict[str, dict[str, float]]:
    """Per joint: RMS error and exo torque, and the joint's muscles' stimulation (RMS over the
    muscles) and fatigue (mean over the muscles; 0 where the joint has none)."""
    out = {}
    for j in JOINT_NAMES:
        muscles = by_joint[j]
        stim = [run["rms_stimulation_us"][m] for m in muscles]
        fatigue = [run["mean_fatigue"][m] for m in muscles]
        out[j] = {"error": run["rms_tracking_error_deg"][j], "exo": run["rms_exo_torque_nm"][j],
                  "stim": float(np.sqrt(np.mean(np.square(stim)))) if stim else 0.0,
                  "fatigue": float(np.mean(fatigue)) if fatigue else 0.0}
    return out


def _ratio(value: float, reference: float) -> float | None:
    """value / reference, None where the reference is 0 (nothing to normalise by)."""
    return value / reference if reference > 0 else None


def normalised_table(summaries: dict[str, dict], by_joint: dict[str, list[str]]) -> list[dict]:
    """One row per variant: overall metrics and per-joint metrics, each with its value
    normalised to the HAPC run (HAPC = 1), and the sums of the normalised costs."""
    reference = summaries[REFERENCE]["whole_run"]
    ref_overall = reference["overall"]
    ref_joints = joint_metrics(reference, by_joint)
    rows = []
    for variant, summary in summaries.items():
        run = summary["whole_run"]
        row: dict = {"variant": variant}
        total = 0.0
        for metric in METRICS:
            key = SHORT[metric]
            value = run["overall"][metric]
            norm = _ratio(value, ref_overall[metric])
            row[key], row[f"{key}_norm"] = value, norm
            total += norm or 0.0
        row["sum_norm"] = total
        for joint, values in joint_metrics(run, by_joint).items():
            joint_total = 0.0
            for key, value in values.items():
                norm = _ratio(value, ref_joints[joint][key])
                row[f"{key}_{joint}"], row[f"{key}_{joint}_norm"] = value, norm
                joint_total += norm or 0.0
            row[f"sum_{joint}_norm"] = joint_total
        rows.append(row)
    return rows


def _percent(new: float, old: float) -> float | None:
    return 100.0 * (new - old) / old if old > 0 else None


def hpc_to_hapc_changes(summaries: dict[str, dict], by_joint: dict[str, list[str]],
                        reported: dict[str, float]) -> list[dict]:
    """% change from HPC to HAPC per joint kind, quantity and leg (paper Fig. 6, §IV-B), with
    the mean over legs and the paper's reported value (`<kind>.<quantity>[.<leg>]` keys)."""
    hpc = joint_metrics(summaries["HPC"]["whole_run"], by_joint)
    hapc = joint_metrics(summaries["HAPC"]["whole_run"], by_joint)
    rows = []
    for kind in ("hip", "knee"):
        for quantity in ("exo", "stim", "error", "fatigue"):
            per_leg = {leg: _percent(hapc[f"{leg}_{kind}"][quantity],
                                     hpc[f"{leg}_{kind}"][quantity]) for leg in LEGS}
            known = [v for v in per_leg.values() if v is not None]
            if not known:
                continue  # e.g. no FES at the hips
            key = f"{kind}.{quantity}"
            rows.append({
                "joint": kind, "quantity": LABEL[quantity], **per_leg,
                "mean": float(np.mean(known)),
                "paper_mean": reported.get(key),
                **{f"paper_{leg}": reported.get(f"{key}.{leg}") for leg in LEGS},
            })
    return rows


def _fmt(value, digits: int = 3) -> str:
    if value is None:
        return "–"
    return f"{value:.{digits}g}" if isinstance(value, float) else str(value)


def write_comparison(out: Path, table: list[dict], changes: list[dict] | None,
                     scenario_name: str) -> None:
    """comparison.csv, comparison.json and comparison.md in `out`."""
    with (out / "comparison.csv").open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(table[0]))
        writer.writeheader()
        writer.writerows([{k: "" if v is None else v for k, v in row.items()} for row in table])
    (out / "comparison.json").write_text(json.dumps(
        {"scenario": scenario_name, "reference": REFERENCE, "variants": table,
         "hpc_to_hapc_percent": changes}, indent=2) + "\n")
    lines = [f"{MD_TITLE}{scenario_name}", "",
             f"Whole-run metrics, normalised to {REFERENCE} = 1 (value in brackets).", "",
             "| variant | tracking error | robotic assistance | FES | fatigue | sum |",
             "|---|---|---|---|---|---|"]
    for row in table:
        cells = [f"{_fmt(row[f'{k}_norm'])} ({_fmt(row[k])})" for k in
                 ("error", "exo", "stim", "fatigue")]
        lines.append(f"| {row['variant']} | " + " | ".join(cells)
                     + f" | {_fmt(row['sum_norm'])} |")
    lines += ["", "Units: tracking error deg RMS, robotic assistance N·m RMS, FES µs RMS, "
              "fatigue mean 1 − μ (estimated).", ""]
    lines += ["Per joint, sum of the normalised costs:", "",
              "| variant | " + " | ".join(JOINT_NAMES) + " |",
              "|---|" + "---|" * len(JOINT_NAMES)]
    for row in table:
        lines.append(f"| {row['variant']} | "
                     + " | ".join(_fmt(row[f"sum_{j}_norm"]) for j in JOINT_NAMES) + " |")
    if changes:
        lines += ["", "## HPC → HAPC change (%), simulated vs the paper's pilot (§IV-B)", "",
                  "| joint | quantity | right | left | mean | paper |", "|---|---|---|---|---|---|"]
        for c in changes:
            paper = c["paper_mean"]
            if paper is None and (c["paper_right"] is not None or c["paper_left"] is not None):
                paper = f"right {_fmt(c['paper_right'])}, left {_fmt(c['paper_left'])}"
            lines.append(f"| {c['joint']} | {c['quantity']} | {_fmt(c['right'])} | "
                         f"{_fmt(c['left'])} | {_fmt(c['mean'])} | {_fmt(paper)} |")
    (out / "comparison.md").write_text("\n".join(lines) + "\n")


def _cell_value(text: str) -> float | str | None:
    """A comparison.csv cell: a number, empty (None) or a label."""
    if text == "":
        return None
    try:
        return float(text)
    except ValueError:
        return text


def read_comparison(folder: Path) -> tuple[str | None, list[dict], str]:
    """A comparison folder's scenario name (None if not recorded) and table (one row per
    variant, as `normalised_table`), from comparison.json or else comparison.csv, and the file
    read. Raises ValueError naming the files if neither holds a table."""
    try:
        data = json.loads((folder / "comparison.json").read_text(encoding="utf-8"))
        table = data["variants"]
        if isinstance(table, list) and table and all(isinstance(r, dict) for r in table):
            name = data.get("scenario")
            return (name if isinstance(name, str) else None), table, "comparison.json"
    except (OSError, ValueError, KeyError, TypeError):
        pass
    try:
        with (folder / "comparison.csv").open(newline="", encoding="utf-8") as f:
            table = [{k: _cell_value(v or "") for k, v in row.items() if k is not None}
                     for row in csv.DictReader(f)]
    except (OSError, UnicodeDecodeError, csv.Error):
        table = []
    if not table:
        raise ValueError(f"{folder}: neither comparison.json nor comparison.csv holds a "
                         "comparison table")
    return _name_in_markdown(folder / "comparison.md"), table, "comparison.csv"


def _name_in_markdown(file: Path) -> str | None:
    """The scenario name in comparison.md's title line, None if it has none."""
    try:
        first = file.read_text(encoding="utf-8").partition("\n")[0]
    except (OSError, UnicodeDecodeError):
        return None
    return (first.removeprefix(MD_TITLE) or None) if first.startswith(MD_TITLE) else None
