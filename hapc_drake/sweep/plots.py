"""A sweep's figures: each headline metric against the swept parameters — lines with the spread
over seeds (and over the other parameters) for one parameter or many, heat maps for two."""

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

HEADLINE = {"rms_tracking_error_deg": "RMS tracking error (deg)",
            "rms_exo_torque_nm": "RMS exo torque (N·m)",
            "rms_stimulation_us": "RMS stimulation (µs)",
            "mean_fatigue": "mean fatigue 1 − μ"}


def _ok(rows: list[dict]) -> list[dict]:
    return [r for r in rows if r["status"] == "ok"]


def _groups(rows: list[dict]) -> dict[str, list[dict]]:
    """Rows by controller variant (one group, "", when the sweep does not vary it)."""
    groups: dict[str, list[dict]] = {}
    for r in rows:
        groups.setdefault(r["variant"] or "", []).append(r)
    return groups


def lines(ax, rows: list[dict], path: str, metric: str) -> None:
    """Mean over the rest (seeds, other parameters) against `path`, min–max band, per variant."""
    for variant, mine in _groups(rows).items():
        xs = sorted({r["values"][path] for r in mine})
        ys = [[r["metrics"][metric] for r in mine if r["values"][path] == x] for x in xs]
        mean = [float(np.mean(y)) for y in ys]
        ax.plot(xs, mean, "o-", label=variant or None)
        ax.fill_between(xs, [min(y) for y in ys], [max(y) for y in ys], alpha=0.2)
    ax.set_xlabel(path)
    ax.grid(alpha=0.3)


def heat_map(ax, rows: list[dict], paths: tuple[str, str], metric: str,
             limits: tuple[float, float] | None = None):
    """Mean of `metric` over seeds on the grid of two parameters (colour scale `limits`, else
    the data's); returns the image."""
    xs = sorted({r["values"][paths[0]] for r in rows})
    ys = sorted({r["values"][paths[1]] for r in rows})
    grid = np.full((len(ys), len(xs)), np.nan)
    for i, y in enumerate(ys):
        for j, x in enumerate(xs):
            cell = [r["metrics"][metric] for r in rows
                    if r["values"][paths[0]] == x and r["values"][paths[1]] == y]
            if cell:
                grid[i, j] = np.mean(cell)
    low, high = limits if limits is not None else (None, None)
    image = ax.imshow(grid, origin="lower", aspect="auto", cmap="viridis", vmin=low, vmax=high)
    ax.set_xticks(range(len(xs)), [f"{x:g}" for x in xs])
    ax.set_yticks(range(len(ys)), [f"{y:g}" for y in ys])
    ax.set_xlabel(paths[0])
    ax.set_ylabel(paths[1])
    for i in range(len(ys)):
        for j in range(len(xs)):
            if np.isfinite(grid[i, j]):
                ax.text(j, i, f"{grid[i, j]:.3g}", ha="center", va="center", fontsize=7,
                        color="w")
    return image


def write_sweep_figures(out: Path, name: str, paths: list[str], rows: list[dict]) -> list[Path]:
    """One figure per headline metric (sweep_<metric>.png) of sweep `name` over the swept
    `paths`; none if nothing is swept or no case ran. Two swept parameters give heat maps (one
    per variant), others lines."""
    ok = _ok(rows)
    if not ok or not paths:
        return []
    files = []
    for metric, label in HEADLINE.items():
        if not all(metric in r["metrics"] for r in ok):
            continue
        groups = _groups(ok)
        if len(paths) == 2:
            fig, axes = plt.subplots(1, len(groups), figsize=(4.5 * len(groups), 3.8),
                                     squeeze=False)
            for ax, (variant, mine) in zip(axes[0], groups.items(), strict=True):
                fig.colorbar(heat_map(ax, mine, (paths[0], paths[1]), metric), ax=ax)
                ax.set_title(f"{variant} {label}".strip(), fontsize=9)
        else:
            fig, axes = plt.subplots(1, len(paths), figsize=(4.5 * len(paths), 3.6),
                                     squeeze=False, sharey=True)
            for ax, path in zip(axes[0], paths, strict=True):
                lines(ax, ok, path, metric)
            axes[0, 0].set_ylabel(label)
            if any(groups):
                axes[0, 0].legend(fontsize=8)
        fig.suptitle(f"sweep {name}: {label} (mean over the rest; band: min–max)"
                     if len(paths) != 2 else f"sweep {name}: {label} (mean over "
                     "seeds)", fontsize=10)
        fig.tight_layout()
        file = out / f"sweep_{metric}.png"
        fig.savefig(file, dpi=100)
        plt.close(fig)
        files.append(file)
    return files


def figure_findings(path: Path, paths: list[str], robustness) -> None:
    """Over a two-parameter patient grid: the EPC/HAPC assistance ratio (mean over seeds) and,
    per finding, the share of seeds where it holds."""
    from hapc_drake.sweep.analysis import FINDINGS

    if len(paths) != 2:
        return
    rows = [{"values": dict(zip(paths, key[:2], strict=True)), "metrics": dict(
        ratio=p["epc_hapc_assistance"], **{f: float(p["holds"][f]) for f in FINDINGS})}
        for key, p in robustness.per_patient.items()]
    panels = [("ratio", "EPC / HAPC robotic assistance")] + [
        (f, f.replace("_", " ")) for f in FINDINGS]
    fig, axes = plt.subplots(1, len(panels), figsize=(3.8 * len(panels), 3.8), squeeze=False)
    for i, (ax, (metric, title)) in enumerate(zip(axes[0], panels, strict=True)):
        limits = None if metric == "ratio" else (0.0, 1.0)
        fig.colorbar(heat_map(ax, rows, (paths[0], paths[1]), metric, limits), ax=ax)
        share = "" if metric == "ratio" else f"\n(holds for {100 * robustness.share[metric]:.0f} %)"
        ax.set_title(f"{title}{share}", fontsize=8)
        if i:
            ax.set_ylabel("")
    fig.suptitle("Where the paper's simulated findings hold (cells: EPC/HAPC ratio, then the "
                 "share of seeds for which each finding holds)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
