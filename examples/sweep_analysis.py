"""A small sweep and its analysis: do the paper's simulated findings (Fig. 4) hold for a
patient who strays less, and one who strays more, than the bundled high-error patient?

The example writes a sweep file of its own (the four controllers on the bundled
controller_comparison scenario, the high-error behaviour's knee deviation in swing at −8° and
−16° instead of −12°, `analysis: findings`), runs it with `hapc_drake.sweep` on two Dask
workers, writes the folder `hapc sweep` writes, and analyses the returned `.cases` DataFrame
with pandas: each controller's metrics normalised to HAPC's, and their sum (the paper's cost
sum), per patient.

Run it from the checkout: `python examples/sweep_analysis.py` (about 15 s here); it writes
results/sweep_analysis/ with the sweep file (knee_deviation.yaml), the sweep's folder (sweep/:
cases.csv, findings.json, the figures), the normalised table (normalised.csv) and a figure
(sweep_analysis.png)."""

import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only
import matplotlib.pyplot as plt  # noqa: E402
import pandas as pd  # noqa: E402

import hapc_drake  # noqa: E402

OUT = Path("results/sweep_analysis")
PATH = "human.behaviours[0].deviations[0].amplitude_deg"  # the high-error knee, in swing
VALUES = (-16.0, -8.0)  # the bundled patient's: −12°
VARIANTS = ("HAPC", "HPC", "EPC", "FPC")
ORDER = {v: i for i, v in enumerate(VARIANTS)}
COSTS = {"rms_tracking_error_deg": "error", "rms_exo_torque_nm": "exo",
         "rms_stimulation_us": "stim", "mean_fatigue": "fatigue"}
SPEC = f"""\
name: knee_deviation
description: The four controllers for a patient straying less and more at the knee in swing.
scenario: controller_comparison
analysis: findings
seeds: [1]
variants: [{", ".join(VARIANTS)}]
grid:
  {PATH}: [{", ".join(f"{v:g}" for v in VALUES)}]
"""


def normalised(cases: pd.DataFrame) -> pd.DataFrame:
    """Per patient (swept value) and controller, each cost over HAPC's, their sum over the
    costs the controller has (EPC no stimulation, FPC no exo: README's cost-sum rule) and
    HAPC's sum over the same costs (each of its own is 1)."""
    ok = cases[cases.status == "ok"]
    hapc = ok[ok.variant == "HAPC"].set_index(PATH)
    rows = []
    for _, case in ok.iterrows():
        ref = hapc.loc[case[PATH]]
        ratios = {short: case[m] / ref[m] if ref[m] > 0 else 0.0 for m, short in COSTS.items()}
        rows.append({"knee_deviation_deg": case[PATH], "variant": case.variant, **ratios,
                     "cost_sum": sum(ratios.values()),
                     "hapc_same_costs": float(sum(r > 0 for r in ratios.values()))})
    return pd.DataFrame(rows).sort_values(["knee_deviation_deg", "variant"],
                                          key=lambda c: c.map(ORDER) if c.name == "variant"
                                          else c, ignore_index=True)


def main() -> pd.DataFrame:
    """Write the sweep file, run it, write its folder, tabulate and plot the normalised
    costs."""
    OUT.mkdir(parents=True, exist_ok=True)
    spec = OUT / "knee_deviation.yaml"
    spec.write_text(SPEC, encoding="utf-8")
    sweep = hapc_drake.sweep(spec, workers=2)
    sweep.write(OUT / "sweep", force=True)  # cases.csv, findings.json, figures: as `hapc sweep`
    cases = sweep.cases
    print(cases[["case", PATH, "variant", *COSTS, "status"]].to_string(index=False))
    findings = json.loads((OUT / "sweep" / "findings.json").read_text(encoding="utf-8"))
    print(f"the paper's findings over {findings['patients']} patients:")
    for key, text in findings["findings"].items():
        print(f"  {100 * findings['share'][key]:5.1f} %  {text}")
    table = normalised(cases)
    table.to_csv(OUT / "normalised.csv", index=False)

    fig, axes = plt.subplots(1, 2, figsize=(11, 4), layout="constrained")
    width = 0.2
    for i, variant in enumerate(VARIANTS):
        part = table[table.variant == variant]  # in knee_deviation_deg order
        x = [k + (i - 1.5) * width for k in range(len(part))]
        axes[0].bar(x, part.exo, width, label=variant)
        axes[1].bar(x, part.cost_sum, width, label=variant)
        same = axes[1].scatter(x, part.hapc_same_costs, marker="_", s=300, color="black",
                               label="HAPC's sum over the same costs", zorder=3)
    for ax in axes:
        ax.set_xticks(range(len(VALUES)), [f"{v:g}°" for v in sorted(VALUES)])
        ax.set_xlabel("high-error knee deviation in swing")
    axes[0].set(ylabel="RMS exo torque / HAPC's")
    axes[1].set(ylabel="cost sum (each cost / HAPC's)")
    axes[0].legend(title="controller")
    axes[1].legend(handles=[same], loc="lower right")
    fig.suptitle("controller_comparison: the four controllers for two patients")
    fig.savefig(OUT / "sweep_analysis.png", dpi=110)
    return table


if __name__ == "__main__":
    print(main().to_string(index=False, float_format="%.3f"))
