"""The files of a subject's own model, as `hapc model import` writes them into a folder (the
bundled gait10dof18musc data in models/ are the same kinds of file): what a subject file's
`model:` may name, the checks of such a folder, and the model's total mass."""

from __future__ import annotations

import json
import sys
from pathlib import Path

from hapc_drake.config.typed_yaml import ConfigError

MASS_TOLERANCE = 0.05  # a subject's mass_kg further than this from the model's is worth a warning
SDF_FILE = "leg_h3.sdf"  # the plant: the leg bodies and joints + the H3 links (SDFormat)
MUSCLES_FILE = "muscles.yaml"  # the FES muscles (the schema of models/muscles_gait1018.yaml)
SEGMENTS_FILE = "segments.yaml"  # the plant's segments (the schema of segments_gait1018.yaml)
REPORT_FILE = "model.json"  # what the import read: bodies, joints, muscles
MODEL_FILES = (SDF_FILE, MUSCLES_FILE, SEGMENTS_FILE, REPORT_FILE)
SIDES = ("r", "l")
# Each leg body and the body it must hang from (gait10dof18musc's chain, per side).
LEG_CHAIN = {"femur": "pelvis", "tibia": "femur", "talus": "tibia", "calcn": "talus",
             "toes": "calcn"}
MUSCLE_JOINTS = {"iliopsoas": ("hip",), "glut_max": ("hip",), "vasti": ("knee",),
                 "bifemsh": ("knee",), "rect_fem": ("hip", "knee"),
                 "hamstrings": ("hip", "knee")}
# The bundled gait10dof18musc's files in models/ (tools/derive_reference_data.py; no report).
BUNDLED_FILES = {SDF_FILE: "leg_h3.sdf", MUSCLES_FILE: "muscles_gait1018.yaml",
                 SEGMENTS_FILE: "segments_gait1018.yaml"}


def model_folder_problem(folder: Path) -> str | None:
    """Why `folder` cannot be a subject's model (not a folder, a file missing), or None."""
    if not folder.is_dir():
        return "no such folder" if not folder.exists() else "is a file, not a folder"
    missing = [name for name in MODEL_FILES if not (folder / name).is_file()]
    if missing:
        return f"has no {', '.join(missing)}"
    return None


def model_total_mass_kg(folder: Path) -> float:
    """The total mass (kg) of every body of the imported model, from its report."""
    return float(json.loads((folder / REPORT_FILE).read_text(encoding="utf-8"))["total_mass_kg"])


_warned: set[tuple[str, float]] = set()


def warn_if_mass_differs(subject_mass_kg: float, folder: Path, file: Path | str) -> None:
    """Say on stderr, once per process for a folder and mass, that the subject file's mass_kg is
    more than 5 % from the imported model's (the plant keeps the model's masses)."""
    try:
        model_mass = model_total_mass_kg(folder)
    except (OSError, ValueError, KeyError, TypeError) as err:
        raise ConfigError(file, "model", f"must be a folder `hapc model import` wrote: "
                          f"{folder / REPORT_FILE} has no total_mass_kg ({err})") from None
    key = (str(folder), subject_mass_kg)
    if abs(subject_mass_kg - model_mass) <= MASS_TOLERANCE * model_mass or key in _warned:
        return
    _warned.add(key)
    print(f"hapc: warning: {file}: mass_kg {subject_mass_kg:g} kg differs by "
          f"{100 * (subject_mass_kg / model_mass - 1):+.0f} % from the model's {model_mass:.2f} kg "
          f"({folder / REPORT_FILE}); the plant keeps the model's masses (mass_kg and "
          "height_m do not scale an imported model)", file=sys.stderr)
