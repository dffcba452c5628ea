"""model.json: the report of an import, what the plant and the FES muscles were built from: the
source, every body's mass properties, every joint's location, the plant's lumped feet, and the
FES muscles' parameters with their moment-arm and MTU-length curves (our signs)."""

from __future__ import annotations

import json
import re

import numpy as np

from hapc_drake.model_import.leg import leg
from hapc_drake.model_import.mass_properties import MassProperties
from hapc_drake.model_import.muscle_file import PARAMETERS
from hapc_drake.model_import.osim_reader import SIDES, Joint, Muscle, OsimModel
from hapc_drake.model_import.rounding import significant, sweep_value

CREDIT = ("the gait10dof18musc model family: OpenSim project, Ajay Seth et al. (based on Delp "
          "et al. 1990), CC BY 3.0")


def _list(values) -> list[float]:
    return [significant(v) for v in np.ravel(values)]


def _mass(m: MassProperties) -> dict:
    return {"mass_kg": significant(m.mass_kg), "com_m": _list(m.com_m),
            "inertia_kg_m2": _list(m.inertia_kg_m2)}


def _joint(j: Joint) -> dict:
    out = {"type": j.kind, "parent": j.parent, "child": j.child,
           "coordinates": list(j.coordinates),
           "location_in_parent_m": _list(j.location_in_parent_m)}
    if j.child_origin_by_flexion_m is not None:
        out["child_origin_by_flexion_m"] = [
            [significant(row[0]), *(sweep_value(v) for v in row[1:])]
            for row in j.child_origin_by_flexion_m]
    return out


def _muscle(m: Muscle) -> dict:
    out = {"model": m.kind, **{key: significant(getattr(m, key)) for key in PARAMETERS}}
    for quantity in ("moment_arm_m", "mtu_length_m"):
        out[quantity] = {joint: [[significant(a), sweep_value(v)]
                                 for a, v in zip(s.angles_deg, getattr(s, quantity), strict=True)]
                         for joint, s in m.sweeps.items()}
    out["path_points"] = [{"body": p.body, "location_m": _list(p.location_m)}
                          for p in m.path_points]
    return out


def report(model: OsimModel) -> dict:
    """The report of `model` as a JSON-ready dict (see the README for every field's meaning)."""
    src = model.source
    legs = [leg(model, side) for side in SIDES]
    return {
        "source": {"file": src.file, "model_name": src.model_name, "sha256": src.sha256,
                   "opensim_version": src.opensim_version, "credit": CREDIT},
        "total_mass_kg": significant(model.total_mass_kg),
        "bodies": {name: _mass(b.mass) for name, b in model.bodies.items()},
        "joints": {name: _joint(j) for name, j in model.joints.items()},
        "lumped": {f"foot_{g.side}": {"bodies": list(g.foot_bodies), "frame": f"tibia_{g.side}",
                                      **_mass(g.foot)} for g in legs},
        "muscles": {name: _muscle(m) for name, m in model.muscles.items()},
    }


NUMBER_LIST = re.compile(r"\[\s+([-+0-9.e,\s]+?)\s+\]")  # a list of numbers json.dumps spread out


def report_text(model: OsimModel) -> str:
    """model.json's text: indented, with each list of numbers on one line."""
    def one_line(match: re.Match) -> str:
        return "[" + ", ".join(v.strip() for v in match.group(1).split(",")) + "]"
    return NUMBER_LIST.sub(one_line, json.dumps(report(model), indent=1)) + "\n"
