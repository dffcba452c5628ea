"""A sweep's figures: each headline metric against the swept parameters — per variant the mean,
every case as a dot and the min–max band over seeds (and the other parameters) for one
parameter or many, heat maps of the mean with each cell's range for two — at a readable size,
on scales no narrower than a tenth of the largest value (so that the seeds' noise does not
pass for an effect), and saying where a parameter does not act in a variant."""

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from hapc_drake.comparison.tables import SHORT, variant_costs  # noqa: E402
from hapc_drake.controller.variants import VARIANT_FLAGS  # noqa: E402
from hapc_drake.results.plots import (  # noqa: E402
    VARIANT_COLOURS,
    note,
    save,
    title_width,
    wrapped,
)

HEADLINE = {"rms_tracking_error_deg": "RMS tracking error (deg)",
            "rms_exo_torque_nm": "RMS exo torque (N·m)",
            "rms_stimulation_us": "RMS stimulation (µs)",
            "mean_fatigue": "mean fatigue 1 − μ"}
# Parameters that act only where the variant adapts, or has the actuator: path → (flag, why).
ACTS_WITH = {"controller.phi_e": ("adapt_exo", "it does not adapt K"),
             "controller.phi_f": ("adapt_fes", "it does not adapt γ"),
             "controller.k0_nm_per_rad": ("exo", "it has no exoskeleton")}
LACKING = {"exo": "it has no exoskeleton", "stim": "it has no FES", "fatigue": "it has no FES"}
MIN_SPAN = 0.1  # a value axis or colour scale spans at least this share of the largest value
DPI = 110


def _ok(rows: list[dict]) -> list[dict]:
    """The cases that ran."""
    return [r for r in rows if r["status"] == "ok"]


def _groups(rows: list[dict]) -> dict[str, list[dict]]:
    """Rows by controller variant (one group, "", when the sweep does not vary it)."""
    groups: dict[str, list[dict]] = {}
    for r in rows:
        groups.setdefault(r["variant"] or "", []).append(r)
    return groups


def not_acting(path: str, variant: str) -> str | None:
    """Why the swept `path` has no effect in `variant` ('controller.phi_e does not act in HPC:
    it does not adapt K'); None where it acts, or is not known not to."""
    rule, flags = ACTS_WITH.get(path), VARIANT_FLAGS.get(variant)
    if rule is None or flags is None or getattr(flags, rule[0]):
        return None
    return f"{path} does not act in {variant}: {rule[1]}"


def not_applicable(variant: str, metric: str) -> str | None:
    """Why `metric` does not apply to `variant` ('n/a for FPC: it has no exoskeleton'), None
    where it does."""
    cost = SHORT.get(metric)
    if cost is None or cost in variant_costs(variant):
        return None
    return f"{HEADLINE[metric]}: n/a for {variant}, {LACKING[cost]}"


def wrapped_path(path: str, width: int) -> str:
    """A dotted scenario path broken into lines at its dots."""
    return "\n".join(line.replace(". ", ".") for line in wrapped(path.replace(".", ". "),
                                                                   width).split("\n"))


def spread_limits(values: list[float]) -> tuple[float, float] | None:
    """Limits around `values` spanning at least MIN_SPAN of their largest magnitude (a flat
    metric then looks flat), not below 0 when no value is; None when all are 0."""
    finite = np.asarray(values, dtype=float)
    finite = finite[np.isfinite(finite)]
    top = float(np.max(np.abs(finite))) if finite.size else 0.0
    if top == 0.0:
        return None
    low, high = float(finite.min()), float(finite.max())
    pad = max(MIN_SPAN * top - (high - low), 0.0) / 2 + 0.05 * (high - low)
    low, high = low - pad, high + pad
    if finite.min() >= 0.0 > low:
        low, high = 0.0, high - low
    return low, high


def _grid(rows: int, cols: int, width: float, height: float) -> tuple[Figure, np.ndarray]:
    """A figure of rows × cols panels of width × height inches (and room for the title)."""
    return plt.subplots(rows, cols, figsize=(width * cols, height * rows + 1.2),
                           squeeze=False, layout="constrained")


def lines(ax, rows: list[dict], path: str, metric: str) -> list[float]:
    """Per variant against `path`: the mean over the rest (seeds, other parameters) with its
    min–max band and every case as a dot, labelled with how far the means differ against how
    far the cases at one value do; dotted, and said below the axis, where `path` does not act
    in the variant. Returns the values drawn."""
    drawn, notes = [], []
    for i, (variant, mine) in enumerate(_groups(rows).items()):
        colour = VARIANT_COLOURS[i % len(VARIANT_COLOURS)]
        lacks = not_applicable(variant, metric)
        if lacks:
            notes.append(lacks)
            continue
        xs = sorted({r["values"][path] for r in mine})
        ys = [[r["metrics"][metric] for r in mine if r["values"][path] == x] for x in xs]
        mean = [float(np.mean(y)) for y in ys]
        low, high = [min(y) for y in ys], [max(y) for y in ys]
        why = not_acting(path, variant)
        notes += [why] if why else []
        label = (f"{variant or 'mean'}: means differ by {max(mean) - min(mean):.2g}, cases at "
                 f"one value by up to {max(h - lo for h, lo in zip(high, low, strict=True)):.2g}"
                 + (" (does not act)" if why else ""))
        ax.plot(xs, mean, linestyle=":" if why else "-", marker="o", color=colour,
                label=wrapped(label, 34))
        ax.fill_between(xs, low, high, color=colour, alpha=0.15, linewidth=0)
        dots = [(x, y) for x, values in zip(xs, ys, strict=True) for y in values]
        ax.plot(*zip(*dots, strict=True), linestyle="none", marker=".", color=colour,
                alpha=0.5, label="_nolegend_")
        drawn += [y for values in ys for y in values]
    ax.set_xlabel("\n".join([wrapped_path(path, 60), *(wrapped(n, 60) for n in notes)]))
    if drawn:
        ax.legend(fontsize=7.5, loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0)
    ax.grid(alpha=0.3)
    return drawn


def heat_map(ax, rows: list[dict], paths: tuple[str, str], metric: str,
             limits: tuple[float, float] | None = None, spread: bool = True):
    """Mean of `metric` over seeds on the grid of two parameters, with each cell's range over
    its cases (± half of it) when `spread`; colour scale `limits`, else the means' (see
    `spread_limits`). Returns the image."""
    xs = sorted({r["values"][paths[0]] for r in rows})
    ys = sorted({r["values"][paths[1]] for r in rows})
    grid = np.full((len(ys), len(xs)), np.nan)
    half = np.full_like(grid, np.nan)  # stays NaN for a cell of one case
    for i, y in enumerate(ys):
        for j, x in enumerate(xs):
            cell = [r["metrics"][metric] for r in rows
                    if r["values"][paths[0]] == x and r["values"][paths[1]] == y]
            if cell:
                grid[i, j] = np.mean(cell)
            if len(cell) > 1:
                half[i, j] = (max(cell) - min(cell)) / 2
    low, high = limits or spread_limits(list(grid.ravel())) or (None, None)
    image = ax.imshow(grid, origin="lower", aspect="auto", cmap="viridis", vmin=low, vmax=high)
    ax.set_xticks(range(len(xs)), [f"{x:g}" for x in xs])
    ax.set_yticks(range(len(ys)), [f"{y:g}" for y in ys])
    ax.set_xlabel(wrapped_path(paths[0], 50))
    ax.set_ylabel(wrapped_path(paths[1], 36))
    for i in range(len(ys)):
        for j in range(len(xs)):
            if np.isfinite(grid[i, j]):
                text = f"{grid[i, j]:.3g}" + (f"\n±{half[i, j]:.2g}" if spread and np.isfinite(
                    half[i, j]) else "")
                ax.text(j, i, text, ha="center", va="center", fontsize=8,
                        color="k" if image.norm(grid[i, j]) > 0.6 else "w")
    return image


def sweep_figure(name: str, paths: list[str], rows: list[dict], metric: str) -> Figure:
    """`metric` of sweep `name` against its swept `paths`: heat maps (one per variant) for two
    parameters, else lines, one panel per parameter on one scale."""
    ok, label = _ok(rows), HEADLINE[metric]
    groups = _groups(ok)
    cols = min(2, len(groups) if len(paths) == 2 else len(paths))
    count = len(groups) if len(paths) == 2 else len(paths)
    fig, axes = _grid(-(-count // cols), cols, 7.0 if len(paths) == 2 else 9.5, 5.0)
    panels = list(axes.ravel())
    for ax in panels[count:]:
        ax.set_visible(False)
    if len(paths) == 2:
        for ax, (variant, mine) in zip(panels, groups.items(), strict=False):
            why = [w for p in paths if (w := not_acting(p, variant))]
            ax.set_title(wrapped(" — ".join([variant or label, *why]), 60), fontsize=10)
            lacks = not_applicable(variant, metric)
            if lacks:
                ax.set(xticks=[], yticks=[])
                note(ax, lacks)
            else:
                fig.colorbar(heat_map(ax, mine, (paths[0], paths[1]), metric), ax=ax,
                             label=label)
        how = "mean over seeds; ± half the range over them; colour scale ≥ 10 % of the largest"
    else:
        drawn = [v for ax, path in zip(panels, paths, strict=False)
                 for v in lines(ax, ok, path, metric)]
        limits = spread_limits(drawn)
        for ax in panels[:count]:
            ax.set_ylabel(label)
            if limits:
                ax.set_ylim(*limits)
        how = ("mean over the rest; band: min–max, dots: every case; scale ≥ 10 % of the "
               "largest value")
    fig.suptitle("\n".join(wrapped(s, title_width(fig)) for s in (f"sweep {name}: {label}",
                                                                 f"({how})")))
    return fig


def write_sweep_figures(out: Path, name: str, paths: list[str], rows: list[dict]) -> list[Path]:
    """One figure per headline metric (sweep_<metric>.png) of sweep `name` over the swept
    `paths`; none if nothing is swept or no case ran. Two swept parameters give heat maps (one
    per variant), others lines."""
    ok = _ok(rows)
    if not ok or not paths:
        return []
    return [save(sweep_figure(name, paths, rows, metric), out / f"sweep_{metric}.png", DPI)
            for metric in HEADLINE if all(metric in r["metrics"] for r in ok)]


def findings_figure(paths: list[str], robustness) -> Figure:
    """Over a two-parameter patient grid: the EPC/HAPC assistance ratio (mean over seeds, with
    its range) and, per finding, the share of seeds where it holds."""
    from hapc_drake.sweeping.analysis import FINDINGS

    rows = [{"values": dict(zip(paths, key[:2], strict=True)), "metrics": dict(
        ratio=p["epc_hapc_assistance"], **{f: float(p["holds"][f]) for f in FINDINGS})}
        for key, p in robustness.per_patient.items()]
    panels = [("ratio", "EPC / HAPC robotic assistance (mean over seeds, ± half the range)")]
    panels += [(f, f"{text} — holds for {100 * robustness.share[f]:.0f} % of the patients")
               for f, text in FINDINGS.items()]
    cols = 3
    fig, axes = _grid(-(-len(panels) // cols), cols, 5.8, 4.8)
    for ax in list(axes.ravel())[len(panels):]:
        ax.set_visible(False)
    for ax, (metric, title) in zip(axes.ravel(), panels, strict=False):
        ratio = metric == "ratio"
        fig.colorbar(heat_map(ax, rows, (paths[0], paths[1]), metric,
                              None if ratio else (0.0, 1.0), spread=ratio), ax=ax,
                     label="EPC / HAPC" if ratio else "share of seeds where it holds")
        ax.set_title(wrapped(title, 48), fontsize=9)
    fig.suptitle(wrapped(f"Where the paper's simulated findings hold over {robustness.patients} "
                         "patients (grid × seeds): the EPC/HAPC assistance ratio, then the share "
                         "of seeds for which each finding holds", title_width(fig)))
    return fig


def figure_findings(path: Path, paths: list[str], robustness) -> None:
    """findings.png (see `findings_figure`); nothing unless two parameters are swept."""
    if len(paths) == 2:
        save(findings_figure(paths, robustness), path, DPI)
