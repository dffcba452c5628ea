"""A study in a few lines: how the ILC forgetting factor φ_e of the exoskeleton's stiffness
changes tracking and robotic assistance in the paper's high/low-error scenario.

Run it from the checkout: `python examples/phi_e_study.py` (about 20 s here); it writes
results/phi_e_study/ with one run's folder per value, a table and a figure."""

from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only
import matplotlib.pyplot as plt  # noqa: E402
import pandas as pd  # noqa: E402

import hapc_drake  # noqa: E402

OUT = Path("results/phi_e_study")
VALUES = (0.80, 0.90, 0.95)  # the paper's φ_e is 0.95


def main() -> pd.DataFrame:
    """Run the scenario at each φ_e, keep each run's folder, tabulate and plot the metrics."""
    rows = []
    for phi_e in VALUES:
        run = hapc_drake.run("high_low_error", overrides={"controller.phi_e": phi_e})
        run.write(OUT / f"phi_e_{phi_e:.2f}", animation=False, force=True)
        for behaviour, metrics in run.summary["behaviours"].items():
            overall = metrics["overall"]
            rows.append({"phi_e": phi_e, "behaviour": behaviour,
                         "error_deg": overall["rms_tracking_error_deg"],
                         "exo_nm": overall["rms_exo_torque_nm"]})
    table = pd.DataFrame(rows)
    table.to_csv(OUT / "phi_e_study.csv", index=False)
    fig, axes = plt.subplots(1, 2, figsize=(10, 4), layout="constrained")
    for (behaviour, part), marker in zip(table.groupby("behaviour"), "os", strict=False):
        axes[0].plot(part.phi_e, part.error_deg, marker=marker, label=behaviour)
        axes[1].plot(part.phi_e, part.exo_nm, marker=marker, label=behaviour)
    axes[0].set(xlabel="φ_e", ylabel="RMS tracking error (deg)")
    axes[1].set(xlabel="φ_e", ylabel="RMS exo torque (N·m)")
    axes[0].legend(title="behaviour")
    fig.suptitle("high_low_error: the exo's ILC forgetting factor φ_e")
    fig.savefig(OUT / "phi_e_study.png", dpi=110)
    return table


if __name__ == "__main__":
    print(main().to_string(index=False))
