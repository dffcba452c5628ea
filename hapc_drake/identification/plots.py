"""The fit figure: measured vs fitted force over the whole protocol with the staircase,
fatigue and recovery tests shaded, the pulse widths, the residual, and the model's fitness μ."""

from __future__ import annotations

import textwrap
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only; no display needed
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from hapc_drake.identification.fit import FitResult  # noqa: E402

SHADES = {"staircase": "tab:blue", "fatigue": "tab:red", "recovery": "tab:green"}


def _shade(ax, result: FitResult, labels: bool = False) -> None:
    for name, t0, t1 in result.data.segments.spans():
        ax.axvspan(t0, t1, color=SHADES[name], alpha=0.08, linewidth=0,
                   label=f"{name} test" if labels else None)


def fit_figure(result: FitResult, title: str = "") -> Figure:
    """The fit over the protocol: force measured and fitted, pulse width with the fitted
    threshold and saturation, the residual, and the model's fitness and activation; `title`
    (else the file and the fit's quality) wrapped to the figure's width."""
    d, m = result.data, result.model
    t = d.time_s
    fig, axes = plt.subplots(4, 1, figsize=(13, 10), sharex=True, layout="constrained",
                             gridspec_kw={"height_ratios": [3, 1, 1, 1]})
    ax = axes[0]
    _shade(ax, result, labels=True)
    ax.plot(t[d.mask], d.force_n[d.mask], color="0.55", linewidth=0.5, label="measured")
    ax.plot(t, m.force_n, color="tab:orange", linewidth=1.0, label="fitted model")
    ax.set_ylabel("force (N)")
    ax.legend(loc="upper left", fontsize=8, ncol=5)
    fig.suptitle("\n".join(textwrap.wrap(
        title or f"{Path(d.file).name}: RMS residual {result.rms_n:.3g} N (noise "
        f"{result.noise_n:.3g} N), R² {result.r2:.4f}", 140)), fontsize=11)
    ax = axes[1]
    _shade(ax, result)
    ax.step(t, d.pulse_width_us, where="post", color="k", linewidth=0.7,
            label="pulse width commanded")
    for name, color in (("u_thr_us", "tab:purple"), ("u_sat_us", "tab:brown")):
        ax.axhline(result.value(name), color=color, linestyle="--", linewidth=0.8,
                   label=f"{name[:5]} {result.value(name):.0f} µs")
    ax.set_ylabel("pulse width (µs)")
    ax.legend(loc="upper left", fontsize=8, ncol=3)
    ax = axes[2]
    _shade(ax, result)
    resid = np.where(d.mask, m.force_n - d.force_n, np.nan)
    ax.plot(t, resid, color="0.3", linewidth=0.4)
    ax.axhline(0.0, color="k", linewidth=0.6)
    ax.set_ylabel("residual (N)")
    ax = axes[3]
    _shade(ax, result)
    ax.plot(t, m.fitness, color="tab:red", linewidth=1.0, label="fitness μ")
    ax.plot(t, m.activation, color="tab:blue", linewidth=0.5, alpha=0.6, label="activation a")
    ax.set_ylim(-0.02, 1.05)
    ax.set_ylabel("model state")
    ax.set_xlabel("time (s)")
    ax.legend(loc="lower left", fontsize=8, ncol=2)
    return fig


def figure_fit(result: FitResult, path: Path, title: str = "") -> Path:
    """Write the fit figure (see `fit_figure`) as a PNG; returns its path."""
    fig = fit_figure(result, title)
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
