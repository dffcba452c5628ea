"""The reference path Q_ref: a closed hip–knee curve from healthy gait (loading response
flattened), read from models/reference_path.csv (degrees at the file edge, radians here)."""

import functools
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.interpolate import CubicSpline

from hapc_drake.config.data_files import models_dir

PATH_FILE = "reference_path.csv"


@dataclass(frozen=True)
class ReferencePath:
    """Path samples uniform in the healthy subject's time: phase (N,), points (N, 2) [hip, knee]
    in rad; `spline(phase)` is the periodic cubic through them (with derivatives)."""

    phase: np.ndarray
    points: np.ndarray
    spline: CubicSpline

    def at(self, phase: np.ndarray, derivative: int = 0) -> np.ndarray:
        """Hip and knee (rad) of the path at gait phase in [0,1) (or its phase derivatives)."""
        return self.spline(np.mod(phase, 1.0), derivative)


def read_path_csv(file: Path) -> ReferencePath:
    """Read a `phase,hip_deg,knee_deg` CSV (lines starting with # are comments)."""
    lines = [ln.strip() for ln in Path(file).read_text().splitlines()]
    lines = [ln for ln in lines if ln and not ln.startswith("#")]
    header = lines[0].split(",")
    if header != ["phase", "hip_deg", "knee_deg"]:
        raise ValueError(f"{file}: columns must be phase,hip_deg,knee_deg (got {header})")
    rows = np.array([[float(v) for v in ln.split(",")] for ln in lines[1:]])
    phase = rows[:, 0]
    if not (np.all(np.diff(phase) > 0) and phase[0] >= 0 and phase[-1] < 1):
        raise ValueError(f"{file}: column 'phase' must increase strictly within [0, 1)")
    points = np.deg2rad(rows[:, [header.index("hip_deg"), header.index("knee_deg")]])
    closed_phase = np.append(phase, phase[0] + 1.0)
    closed_points = np.vstack([points, points[:1]])
    spline = CubicSpline(closed_phase, closed_points, bc_type="periodic", axis=0)
    return ReferencePath(phase=phase, points=points, spline=spline)


@functools.lru_cache(maxsize=1)
def default_path() -> ReferencePath:
    """The bundled reference path."""
    return read_path_csv(models_dir() / PATH_FILE)
