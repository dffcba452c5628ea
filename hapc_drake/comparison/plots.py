"""comparison.png: the variants normalised to HAPC, as the paper's Fig. 4 (grouped bars of the
normalised costs, "n/a" where a variant lacks the actuator) beside each variant's cost sum over
what it has. `comparison_figure` builds the Figure from the comparison table, `figure_comparison`
writes it; in the run figures' palette and style (results.plots)."""

from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only; no display needed
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402
from matplotlib.transforms import blended_transform_factory  # noqa: E402

from hapc_drake.comparison.tables import (  # noqa: E402
    COSTS,
    LABEL,
    REFERENCE,
    cost_sum,
    summed_costs,
    variant_costs,
)
from hapc_drake.results.plots import BLACK, VARIANT_COLOURS, save, title_width, wrapped  # noqa: E402

# What comparison.png reads of each row of the comparison table.
COMPARISON_KEYS = ("variant", "error_norm", "exo_norm", "stim_norm", "fatigue_norm", "sum_norm")
HATCHES = ("", "//", "..", "xx", "\\\\", "oo", "++", "--")


def _cost_bars(ax, table: list[dict]) -> None:
    """Grouped bars of each variant's normalised costs; "n/a" where it lacks the actuator,
    "–" where the reference's value is 0 (nothing to normalise by)."""
    width = 0.8 / len(table)
    where = blended_transform_factory(ax.transData, ax.transAxes)
    for i, row in enumerate(table):
        x = np.arange(len(COSTS)) + (i - (len(table) - 1) / 2) * width
        has = variant_costs(row["variant"])
        shown = [k for k, c in enumerate(COSTS) if c in has and row[f"{c}_norm"] is not None]
        bars = ax.bar(x[shown], [row[f"{COSTS[k]}_norm"] for k in shown], width * 0.95,
                      color=VARIANT_COLOURS[i % len(VARIANT_COLOURS)],
                      hatch=HATCHES[i % len(HATCHES)], edgecolor="white", label=row["variant"])
        ax.bar_label(bars, fmt="%.2f", fontsize=7, padding=1)
        for k, c in enumerate(COSTS):
            if k not in shown:
                ax.text(x[k], 0.02, "n/a" if c not in has else "–", transform=where,
                        ha="center", va="bottom", rotation=90, fontsize=9, color="0.2")
    ax.axhline(1.0, color="0.4", linewidth=0.8, linestyle="--")
    ax.set_xticks(np.arange(len(COSTS)), [LABEL[c] for c in COSTS])
    ax.set_ylabel(f"normalised to {REFERENCE} = 1 (dashed)")
    ax.set_xlabel(wrapped("n/a: the variant has no such actuator (EPC no FES, so no stimulation "
                          "or fatigue; FPC no exoskeleton), not a score of 0", 90), fontsize=8)
    ax.legend(fontsize=8, loc="upper left")
    ax.grid(axis="y", alpha=0.3)


def _sum_bars(ax, table: list[dict]) -> None:
    """Each variant's cost sum over what it has (named under its bar), with the reference's
    sum over the same costs (1 each) as a black line across its bar."""
    for i, row in enumerate(table):
        total, _ = cost_sum(row, row["variant"])
        bars = ax.bar([i], [total], 0.7, color=VARIANT_COLOURS[i % len(VARIANT_COLOURS)],
                      hatch=HATCHES[i % len(HATCHES)], edgecolor="white")
        ax.bar_label(bars, fmt="%.2f", fontsize=8, padding=2)
        terms = len(summed_costs(row, row["variant"]))
        ax.plot([i - 0.4, i + 0.4], [terms, terms], color=BLACK, linewidth=2.0,
                label=f"{REFERENCE} over the same costs" if i == 0 else "_nolegend_")
    ax.set_xticks(range(len(table)), [
        f"{row['variant']}\n" + wrapped(" + ".join(summed_costs(row, row["variant"])), 14)
        for row in table], fontsize=8)
    ax.set_ylim(0.0, 1.2 * ax.get_ylim()[1])
    ax.set_title(wrapped("cost sum over the costs each variant has (named below it)", 32),
                 fontsize=10)
    ax.legend(fontsize=8, loc="upper right")
    ax.grid(axis="y", alpha=0.3)


def comparison_figure(table: list[dict], title: str) -> Figure:
    """Grouped bars of the normalised metrics per variant (HAPC = 1), as the paper's Fig. 4,
    and each variant's cost sum over what it has beside HAPC's over the same (rows hold
    COMPARISON_KEYS)."""
    fig, (ax, ax_sum) = plt.subplots(1, 2, figsize=(13, 5.8), width_ratios=[4, 1.6],
                                     layout="constrained")
    _cost_bars(ax, table)
    _sum_bars(ax_sum, table)
    fig.suptitle(wrapped(title, title_width(fig)))
    return fig


def figure_comparison(table: list[dict], path: Path, title: str) -> None:
    """comparison.png (see `comparison_figure`)."""
    save(comparison_figure(table, title), path)
