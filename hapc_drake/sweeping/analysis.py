"""What the two bundled sweeps are for, computed from their cases.csv rows: where the paper's
simulated findings hold over a grid of patients, and which controller setting suits a subject
(the lowest normalised cost within a tracking-error bound)."""

from dataclasses import dataclass

import numpy as np

COSTS = ("rms_tracking_error_deg", "rms_exo_torque_nm", "rms_stimulation_us", "mean_fatigue")
CLOSE = 0.10  # "the rest close": within 10 % of HAPC
SEVERAL = 2.0  # "several times HAPC's robotic assistance": at least twice

FINDINGS = {
    "epc_several_times_assistance": "EPC gives several times (≥ 2×) HAPC's robotic assistance",
    "fpc_more_error_stimulation_fatigue": "FPC has higher error, stimulation and fatigue than "
                                          "HAPC",
    "hpc_more_assistance_rest_close": "HPC gives more robotic assistance than HAPC, the rest "
                                      "within 10 %",
    "hapc_lowest_cost_sum": "HAPC's normalised cost sum is the lowest of the four",
}


def _patients(rows: list[dict], paths: list[str]) -> dict[tuple, dict[str, dict]]:
    """The ok rows by patient (swept values and seed), then by variant."""
    patients: dict[tuple, dict[str, dict]] = {}
    for r in rows:
        if r["status"] == "ok":
            key = (*(r["values"][p] for p in paths), r["seed"])
            patients.setdefault(key, {})[r["variant"]] = r["metrics"]
    return patients


def cost_sum(metrics: dict, reference: dict) -> float:
    """Σ metric / reference's metric over the four costs (a metric the reference has at 0
    counts 0, as a variant without that actuator does in `hapc compare`)."""
    return float(sum(metrics[c] / reference[c] if reference[c] > 0 else 0.0 for c in COSTS))


def finding_holds(v: dict[str, dict]) -> dict[str, bool]:
    """Each finding for one patient, from the four variants' whole-run metrics."""
    hapc, hpc, epc, fpc = v["HAPC"], v["HPC"], v["EPC"], v["FPC"]
    e, a, s, f = COSTS

    def close(x: dict, m: str) -> bool:
        return abs(x[m] - hapc[m]) <= CLOSE * hapc[m]

    sums = {name: cost_sum(x, hapc) for name, x in v.items()}
    return {
        "epc_several_times_assistance": epc[a] >= SEVERAL * hapc[a],
        "fpc_more_error_stimulation_fatigue": fpc[e] > hapc[e] and fpc[s] > hapc[s]
        and fpc[f] > hapc[f],
        "hpc_more_assistance_rest_close": hpc[a] > hapc[a] and close(hpc, e) and close(hpc, s)
        and close(hpc, f),
        "hapc_lowest_cost_sum": sums["HAPC"] <= min(sums.values()),
    }


@dataclass
class Robustness:
    """Per finding, the share of patients where it holds, and per patient the EPC/HAPC
    assistance ratio and which findings hold."""

    patients: int
    share: dict[str, float]
    per_patient: dict[tuple, dict]


def findings_robustness(rows: list[dict], paths: list[str]) -> Robustness:
    """Where each of the paper's findings holds, over every patient with all four variants."""
    patients = {k: v for k, v in _patients(rows, paths).items()
                if {"HAPC", "HPC", "EPC", "FPC"} <= set(v)}
    per = {}
    for key, v in patients.items():
        holds = finding_holds(v)
        ratio = v["EPC"]["rms_exo_torque_nm"] / max(v["HAPC"]["rms_exo_torque_nm"], 1e-12)
        per[key] = {"holds": holds, "epc_hapc_assistance": ratio}
    share = {f: float(np.mean([p["holds"][f] for p in per.values()])) if per else float("nan")
             for f in FINDINGS}
    return Robustness(len(per), share, per)


@dataclass
class Personalised:
    """The chosen setting, the default's, and both settings' metrics and cost sums."""

    choice: dict[str, float]
    default: dict[str, float]
    chosen_metrics: dict
    default_metrics: dict
    cost: float
    candidates: int


def personalise(rows: list[dict], paths: list[str], default: dict[str, float],
                error_bound: float = 1.0) -> Personalised | None:
    """Among the settings whose RMS tracking error is at most `error_bound` × the default's,
    the one with the lowest cost sum normalised to the default setting (mean over seeds);
    None if the default setting is not among the cases."""
    by_setting: dict[tuple, list[dict]] = {}
    for r in rows:
        if r["status"] == "ok":
            by_setting.setdefault(tuple(r["values"][p] for p in paths), []).append(r["metrics"])
    mean = {k: {c: float(np.mean([m[c] for m in ms])) for c in COSTS}
            for k, ms in by_setting.items()}
    key = tuple(default[p] for p in paths)
    if key not in mean:
        return None
    ref = mean[key]
    allowed = {k: m for k, m in mean.items()
               if m[COSTS[0]] <= error_bound * ref[COSTS[0]] + 1e-12}
    best = min(allowed, key=lambda k: cost_sum(allowed[k], ref))
    return Personalised(dict(zip(paths, best, strict=True)), default, allowed[best], ref,
                        cost_sum(allowed[best], ref), len(allowed))


def scenario_snippet(choice: dict[str, float]) -> str:
    """The chosen setting as YAML to paste into a scenario (controller.* paths)."""
    lines = ["controller:"]
    lines += [f"  {path.split('.', 1)[1]}: {value:g}" for path, value in choice.items()
              if path.startswith("controller.")]
    return "\n".join(lines)
