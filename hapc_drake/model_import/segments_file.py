"""The plant's segments of an imported model (the schema of models/segments_gait1018.yaml): the
right leg's thigh, shank and lumped foot (mass, centre of mass, inertia), its joint centres, the
knee centre's travel with the angle, and the model's total mass."""

from __future__ import annotations

import textwrap

from hapc_drake.model_import.leg import Leg, leg
from hapc_drake.model_import.osim_reader import OsimModel
from hapc_drake.model_import.rounding import significant, sweep_value, yaml_list, yaml_number

SIDE = "r"  # the file describes the right leg (the report, model.json, has both)
FRAMES = {"femur": "femur (origin = hip centre)", "tibia": "tibia (origin = knee centre)",
          "foot": "tibia origin, ankle at 0"}


def _segments(g: Leg) -> dict:
    return {"femur": g.femur, "tibia": g.tibia, "foot": g.foot}


def table_lines(g: Leg) -> list[str]:
    """The segments and joint centres as a fixed-width table (for the header)."""
    lines = [f"{'segment':<8} {'mass kg':>8} {'com x':>9} {'com y':>9} {'com z':>9} "
             f"{'Ixx':>9} {'Iyy':>9} {'Izz':>9}  frame of com"]
    for key, m in _segments(g).items():
        c, i = m.com_m, m.inertia_kg_m2
        lines.append(f"{key:<8} {m.mass_kg:>8.4f} {c[0]:>9.5f} {c[1]:>9.5f} {c[2]:>9.5f} "
                     f"{i[0]:>9.6f} {i[1]:>9.6f} {i[2]:>9.6f}  {FRAMES[key]}")
    fmt = "[{:.5f}, {:.5f}, {:.5f}]".format
    return lines + [
        f"hip centre in pelvis frame (m):            {fmt(*g.hip_in_pelvis_m)}",
        f"knee centre (tibia origin) in femur, q=0:  {fmt(*g.knee_in_femur_m)}",
        f"ankle centre in tibia frame (m):           {fmt(*g.ankle_in_tibia_m)}",
        f"foot COM relative to ankle centre (m):     {fmt(*(g.foot.com_m - g.ankle_in_tibia_m))}"]


def header(model: OsimModel, g: Leg) -> list[str]:
    """The comment lines at the head of the file: source, units, frames, the table."""
    src = model.source
    products = "; ".join(f"{k} {', '.join(f'{v:.3g}' for v in m.inertia_kg_m2[3:])}"
                         for k, m in _segments(g).items())
    return [
        *textwrap.wrap(f"Right-leg segments and joint centres of {src.file} (model "
                       f"{src.model_name}). Written by hapc model import (sha256 "
                       f"{src.sha256[:16]}...); do not edit.", 92),
        "Units: SI (m, kg); angles in degrees. The model family: OpenSim's gait10dof18musc by",
        "Ajay Seth et al. (based on Delp et al. 1990), CC BY 3.0.",
        "Frames (OpenSim): x anterior, y superior, z right (lateral for the right leg).",
        "com_m is in the segment frame; inertia_kgm2 is about the COM, axes of the segment",
        "frame (parallel to the pelvis's at zero angles). femur frame origin = hip centre;",
        "tibia frame origin = knee centre (tibia origin at knee angle 0). The foot lumps",
        "talus + calcn + toes welded at ankle angle 0: its com_m is relative to the TIBIA",
        "origin (com_rel_ankle_m relative to the ankle centre), inertia by the parallel-axis",
        "theorem.",
        *textwrap.wrap(f"Products of inertia about the COM (xy, xz, yz; not listed below): "
                       f"{products}.", 92),
        "knee_in_femur_m is the knee centre at knee angle 0; the model's knee translates",
        "slightly with angle (knee_tibia_origin_in_femur, our knee flexion +).",
        "",
        *table_lines(g),
    ]


def segments_text(model: OsimModel) -> str:
    """The segments file of `model`'s right leg."""
    g = leg(model, SIDE)
    lines = [("# " + line).rstrip() for line in header(model, g)]
    lines += [f"model_total_mass_kg: {yaml_number(significant(model.total_mass_kg))}",
              "segments:"]
    sources = {"femur": [f"femur_{SIDE}"], "tibia": [f"tibia_{SIDE}"], "foot": g.foot_bodies}
    for key, m in _segments(g).items():
        i = [yaml_number(significant(v)) for v in m.inertia_kg_m2[:3]]
        lines += [f"  {key}:", f"    source_bodies: [{', '.join(sources[key])}]",
                  f"    mass_kg: {yaml_number(significant(m.mass_kg))}",
                  f"    com_m: {yaml_list(map(significant, m.com_m))}"]
        if key == "foot":
            lines += ["    com_frame: tibia", "    com_rel_ankle_m: "
                      f"{yaml_list(map(significant, m.com_m - g.ankle_in_tibia_m))}"]
        lines.append(f"    inertia_kgm2: {{ixx: {i[0]}, iyy: {i[1]}, izz: {i[2]}}}")
    knee = model.joint_of(f"tibia_{SIDE}").child_origin_by_flexion_m
    lines += ["joints:",
              f"  hip_in_pelvis_m: {yaml_list(map(significant, g.hip_in_pelvis_m))}",
              f"  knee_in_femur_m: {yaml_list(map(significant, g.knee_in_femur_m))}",
              f"  ankle_in_tibia_m: {yaml_list(map(significant, g.ankle_in_tibia_m))}"]
    if knee is not None:
        lines += ["  knee_tibia_origin_in_femur:",
                  f"    knee_flexion_deg: {yaml_list(knee[:, 0])}",
                  f"    x_m: {yaml_list(map(sweep_value, knee[:, 1]))}",
                  f"    y_m: {yaml_list(map(sweep_value, knee[:, 2]))}"]
    return "\n".join(lines) + "\n"
