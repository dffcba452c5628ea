"""Compare controller variants run on the same subject and behaviour: the paper's metrics per
variant normalised to HAPC = 1 (Fig. 4), and the HPC → HAPC changes per joint and leg (Fig. 6).
Pure functions over the runs' summaries, plus writers and a reader of the comparison files.

The cost sum rule: a variant's sum is over the normalised costs it has — tracking error
always, robotic assistance with the exoskeleton, stimulation and fatigue with FES — and is read
beside HAPC's sum over the same costs (1 each). A cost it lacks is not applicable (n/a), never
a score of 0; the paper's Fig. 4 counts it as 0, which gives the same number."""

import csv
import json
from pathlib import Path

import numpy as np

from hapc_drake.config.subject import MuscleParams, channel_side
from hapc_drake.controller.variants import VARIANT_FLAGS
from hapc_drake.ports import JOINT_NAMES, LEGS

REFERENCE = "HAPC"
METRICS = ("rms_tracking_error_deg", "rms_exo_torque_nm", "rms_stimulation_us", "mean_fatigue")
SHORT = {"rms_tracking_error_deg": "error", "rms_exo_torque_nm": "exo",
         "rms_stimulation_us": "stim", "mean_fatigue": "fatigue"}
MD_TITLE = "# Controller comparison: "  # comparison.md's first line, before the scenario name
LABEL = {"error": "tracking error", "exo": "robotic assistance", "stim": "FES", "fatigue":
         "muscle fatigue"}
COSTS = tuple(LABEL)  # the normalised costs, in the tables' order
KEY_OF_LABEL = {label: key for key, label in LABEL.items()}
SUM_RULE = ("Each variant's cost sum is over the normalised costs it has (tracking error always, "
            "robotic assistance with the exoskeleton, FES and fatigue with stimulation), beside "
            f"{REFERENCE}'s sum over the same costs (1 each); a cost it lacks is n/a, not a "
            "score of 0 (the paper's Fig. 4 counts it as 0, which gives the same sums).")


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


def variant_costs(variant: str) -> tuple[str, ...]:
    """The costs a variant has (COSTS keys): tracking error always, robotic assistance with the
    exoskeleton, stimulation and fatigue with FES; all four for a variant not known here."""
    flags = VARIANT_FLAGS.get(variant)
    if flags is None:
        return COSTS
    return ("error", *(("exo",) if flags.exo else ()), *(("stim", "fatigue") if flags.fes else ()))


def summed_costs(row: dict, variant: str, suffix: str = "") -> list[str]:
    """The costs a row's sum is over: those the variant has whose normalised value is known
    (`<cost><suffix>_norm` not None: the reference's value is not 0)."""
    return [k for k in variant_costs(variant) if row.get(f"{k}{suffix}_norm") is not None]


def cost_sum(row: dict, variant: str, suffix: str = "") -> tuple[float, str]:
    """The sum of a row's normalised costs over `summed_costs`, and what it is over
    ("error+exo")."""
    over = summed_costs(row, variant, suffix)
    return float(sum(row[f"{k}{suffix}_norm"] for k in over)), "+".join(over)


def _ratio(value: float, reference: float) -> float | None:
    """value / reference, None where the reference is 0 (nothing to normalise by)."""
    return value / reference if reference > 0 else None


def normalised_table(summaries: dict[str, dict], by_joint: dict[str, list[str]]) -> list[dict]:
    """One row per variant: overall metrics and per-joint metrics, each with its value
    normalised to the HAPC run (HAPC = 1), and the sums of the normalised costs over what the
    variant has (`sum_norm`, `sum_over`; per joint `sum_<joint>_norm`, `sum_<joint>_over`)."""
    reference = summaries[REFERENCE]["whole_run"]
    ref_overall = reference["overall"]
    ref_joints = joint_metrics(reference, by_joint)
    rows = []
    for variant, summary in summaries.items():
        run = summary["whole_run"]
        row: dict = {"variant": variant}
        for metric in METRICS:
            key = SHORT[metric]
            value = run["overall"][metric]
            row[key], row[f"{key}_norm"] = value, _ratio(value, ref_overall[metric])
        row["sum_norm"], row["sum_over"] = cost_sum(row, variant)
        for joint, values in joint_metrics(run, by_joint).items():
            for key, value in values.items():
                norm = _ratio(value, ref_joints[joint][key])
                row[f"{key}_{joint}"], row[f"{key}_{joint}_norm"] = value, norm
            row[f"sum_{joint}_norm"], row[f"sum_{joint}_over"] = cost_sum(row, variant,
                                                                          f"_{joint}")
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


def _hpc_over_hapc(percent: float | None) -> float | None:
    """HPC's value normalised to HAPC's from the HPC → HAPC change (%); None where the change
    is unknown or HAPC's value is 0 (−100 %)."""
    return 100.0 / (100.0 + percent) if percent is not None and percent > -100.0 else None


def hpc_sums(changes: list[dict]) -> list[dict]:
    """Per joint: HPC's cost sum normalised to HAPC (HAPC = 1 per cost) over the quantities
    the changes hold for it, simulated and from the paper's reported changes (HPC / HAPC =
    100 / (100 + change)); the paper's None unless it reports each of those quantities."""
    rows = []
    for joint in JOINT_NAMES:
        leg, kind = joint.split("_")
        mine = sorted((c for c in changes if c["joint"] == kind
                       and _hpc_over_hapc(c[leg]) is not None),
                      key=lambda c: COSTS.index(KEY_OF_LABEL[c["quantity"]]))
        paper = [_hpc_over_hapc(c[f"paper_{leg}"] if c[f"paper_{leg}"] is not None
                                else c["paper_mean"]) for c in mine]
        rows.append({"joint": joint, "over": "+".join(KEY_OF_LABEL[c["quantity"]] for c in mine),
                     "hapc": float(len(mine)),
                     "hpc": float(sum(_hpc_over_hapc(c[leg]) for c in mine)),
                     "paper_hpc": float(sum(paper)) if paper and None not in paper else None})
    return rows


def _fmt(value, digits: int = 3) -> str:
    if value is None:
        return "–"
    return f"{value:.{digits}g}" if isinstance(value, float) else str(value)


def _variant_lines(table: list[dict]) -> list[str]:
    """comparison.md's tables of the variants: whole run, then the cost sums per joint."""
    lines = [f"Whole-run metrics, normalised to {REFERENCE} = 1 (value in brackets; n/a: the "
             "variant has no such actuator).", "",
             "| variant | tracking error | robotic assistance | FES | fatigue | cost sum | over | "
             f"{REFERENCE} over the same |", "|---|---|---|---|---|---|---|---|"]
    for row in table:
        has = variant_costs(row["variant"])
        cells = [f"{_fmt(row[f'{k}_norm'])} ({_fmt(row[k])})" if k in has else "n/a"
                 for k in COSTS]
        over = summed_costs(row, row["variant"])
        lines.append(f"| {row['variant']} | " + " | ".join(cells)
                     + f" | {_fmt(row['sum_norm'])} | {row['sum_over']} | {len(over)} |")
    lines += ["", "Units: tracking error deg RMS, robotic assistance N·m RMS, FES µs RMS, "
              "fatigue mean 1 − μ (estimated).", "", f"Cost sum: {SUM_RULE}", "",
              "Per joint, the cost sum over what the variant and the joint have:", "",
              "| variant | " + " | ".join(JOINT_NAMES) + " |", "|---|" + "---|" * len(JOINT_NAMES)]
    for row in table:
        lines.append(f"| {row['variant']} | " + " | ".join(
            f"{_fmt(row[f'sum_{j}_norm'])} ({row[f'sum_{j}_over']})" for j in JOINT_NAMES) + " |")
    return lines


def _change_lines(changes: list[dict], sums: list[dict]) -> list[str]:
    """comparison.md's HPC → HAPC changes beside the paper's, and HPC's cost sums per joint
    beside those the paper's changes give."""
    lines = ["## HPC → HAPC change (%), simulated vs the paper's pilot (§IV-B)", "",
             "| joint | quantity | right | left | mean | paper |", "|---|---|---|---|---|---|"]
    for c in changes:
        paper = c["paper_mean"]
        if paper is None and (c["paper_right"] is not None or c["paper_left"] is not None):
            paper = f"right {_fmt(c['paper_right'])}, left {_fmt(c['paper_left'])}"
        lines.append(f"| {c['joint']} | {c['quantity']} | {_fmt(c['right'])} | "
                     f"{_fmt(c['left'])} | {_fmt(c['mean'])} | {_fmt(paper)} |")
    lines += ["", f"HPC's cost sum per joint normalised to {REFERENCE} ({REFERENCE} = 1 per cost), "
              "simulated and from the paper's reported changes (HPC / HAPC = 100 / (100 + "
              "change %); – where the paper does not report each of the costs):", "",
              f"| joint | over | {REFERENCE} | HPC | HPC, the paper's |", "|---|---|---|---|---|"]
    lines += [f"| {r['joint']} | {r['over']} | {_fmt(r['hapc'])} | {_fmt(r['hpc'])} | "
              f"{_fmt(r['paper_hpc'])} |" for r in sums]
    return lines


def write_comparison(out: Path, table: list[dict], changes: list[dict] | None,
                     scenario_name: str) -> None:
    """comparison.csv, comparison.json and comparison.md in `out`."""
    with (out / "comparison.csv").open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(table[0]))
        writer.writeheader()
        writer.writerows([{k: "" if v is None else v for k, v in row.items()} for row in table])
    sums = hpc_sums(changes) if changes else None
    (out / "comparison.json").write_text(json.dumps(
        {"scenario": scenario_name, "reference": REFERENCE, "sum_rule": SUM_RULE,
         "variants": table, "hpc_to_hapc_percent": changes, "hpc_sums_vs_paper": sums},
        indent=2) + "\n")
    lines = [f"{MD_TITLE}{scenario_name}", "", *_variant_lines(table)]
    if changes:
        lines += ["", *_change_lines(changes, sums)]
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
