"""The fit as text (the command's table) and as JSON (kept beside the figure)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from hapc_drake.identification.fit import RSE_LIMIT, Estimate, FitResult
from hapc_drake.identification.model import NAMES

UNITS = {"f_max_n": "N", "offset_n": "N", "u_thr_us": "µs", "u_sat_us": "µs", "t_rise_s": "s",
         "t_fall_s": "s", "t_e_s": "s", "t_fat_s": "s", "t_rec_s": "s", "mu_min": "",
         "beta": ""}


def describe_recording(result: FitResult) -> str:
    """One paragraph: what the recording holds."""
    d, s = result.data, result.data.segments
    widths = sorted({p.pulse_width_us for p in s.steps})
    return (f"recording {d.file}: {result.n_samples} samples on a {1 / d.dt_s:g} Hz grid, "
            f"{s.t_stop - s.t_start:.1f} s; staircase {len(s.steps)} steps "
            f"({widths[0]:g}-{widths[-1]:g} µs), fatigue test {s.fatigue.duration_s:.1f} s at "
            f"{s.fatigue.pulse_width_us:g} µs, recovery test {len(s.probes)} probes")


def _rse_cell(e: Estimate) -> str:
    """The relative SE as the table shows it: '-' when held, '>999%' beyond that."""
    if e.se is None:
        return "-"
    if e.rse is None or e.rse >= 10.0:
        return ">999%"
    return f"{100 * e.rse:.1f}%"


def flagged_line(result: FitResult) -> str | None:
    """One line naming the parameters whose relative SE is over RSE_LIMIT (None if none)."""
    flagged = [e for e in result.estimates.values() if e.flagged]
    if not flagged:
        return None
    return (f"flagged, relative SE over the {100 * RSE_LIMIT:.0f} % limit: "
            + ", ".join(f"{e.name} {_rse_cell(e)} ({e.status})" for e in flagged))


def table(result: FitResult) -> str:
    """Parameter table with SE, RSE and status, the flagged parameters, then the notes."""
    rows = [f"{'parameter':<10} {'value':>11} {'SE':>10} {'RSE':>7}  status"]
    notes = []
    for name in NAMES:
        e = result.estimates[name]
        se = "-" if e.se is None else f"{e.se:.3g}"
        rows.append(f"{name:<10} {e.value:>11.5g} {se:>10} {_rse_cell(e):>7}  {e.status}")
        if e.note:
            notes.append(f"  {name}: {e.note}")
    flagged = flagged_line(result)
    lines = rows + ([flagged] if flagged else [])
    return "\n".join(lines + (["notes:", *notes] if notes else []))


def summary(result: FitResult, muscle: str) -> dict:
    """JSON-ready dict of the fit: values, SEs, statuses, the β family, correlations."""
    fam = result.beta_family
    pick = np.unique(np.linspace(0, len(fam.beta) - 1, min(len(fam.beta), 21)).astype(int))
    d = result.data
    return {
        "recording": d.file, "muscle": muscle, "stim_frequency_hz": result.stim_frequency_hz,
        "units": UNITS,
        "rse_limit": RSE_LIMIT,
        "parameters": {n: {"value": e.value, "se": e.se, "rse": e.rse, "status": e.status,
                           "flagged": e.flagged, "note": e.note}
                       for n, e in result.estimates.items()},
        "flagged": [n for n, e in result.estimates.items() if e.flagged],
        "beta_family": {"beta_range": list(fam.beta_range),
                        "jacobian_r2": fam.jacobian_r2,
                        "beta": fam.beta[pick].tolist(), "t_fat_s": fam.t_fat_s[pick].tolist(),
                        "mu_min": fam.mu_min[pick].tolist()},
        "correlation": {"names": list(NAMES),
                        "matrix": np.round(result.correlation, 4).tolist()},
        "staircase": {"pulse_width_us": result.staircase.pulse_width_us.tolist(),
                      "response_n": np.round(result.staircase.response_n, 4).tolist(),
                      "u_thr_us": result.staircase.u_thr_us,
                      "u_sat_us": result.staircase.u_sat_us},
        "segments": [{"name": n, "t_start_s": a, "t_stop_s": b}
                     for n, a, b in d.segments.spans()],
        "fit": {"rms_residual_n": result.rms_n, "noise_n": result.noise_n, "r2": result.r2,
                "n_samples": result.n_samples, "grid_hz": 1.0 / d.dt_s,
                "start_costs_half_ssr": result.starts, "wall_s": result.wall_s},
        "warnings": list(result.warnings),
    }


def write_summary(result: FitResult, muscle: str, path: Path, **extra) -> Path:
    """Write `summary` (plus extra keys) as indented JSON."""
    path = Path(path)
    path.write_text(json.dumps({**summary(result, muscle), **extra}, indent=2,
                               ensure_ascii=False) + "\n", encoding="utf-8")
    return path
