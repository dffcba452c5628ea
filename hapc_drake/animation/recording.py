"""animation.html: a run's logged ticks as one self-contained page (`page.py`) that draws the
walker side-on (`side_view.py`) at FRAME_RATE_HZ, with its clock, behaviour and cycle, the
exo torques, errors and pulse widths, a legend and playback controls. The frames are every
few ticks, their values rounded (points to 1 mm), as compact JSON in the page."""

import time
from pathlib import Path

import numpy as np

from hapc_drake.animation import ANIMATION_FILE
from hapc_drake.animation.page import page_html
from hapc_drake.animation.scene import OFF_RGB, SATURATION_RGB, THRESHOLD_RGB
from hapc_drake.animation.side_view import FAR_SIDE, SideView
from hapc_drake.body.plant import PELVIS_HEIGHT_M
from hapc_drake.config.scenario import LoadedScenario
from hapc_drake.laws.activation import excitations
from hapc_drake.ports import JOINT_NAMES, LEGS, PHASES
from hapc_drake.results.ticks import Ticks
from hapc_drake.sim.ground_reactions import GROUND_REACTIONS

FRAME_RATE_HZ = 25.0  # the page's frames (the live view's too)
MAX_FRAMES = 7500  # 5 minutes at 25 Hz; a longer run gets fewer frames per second
POINT_M = 1e-3  # the points' rounding
MARGIN_M = 0.04  # around the walker's reach over the run, in the view
REFERENCE_RGB = np.array([0.1, 0.75, 0.2])  # the reference posture's knee and ankle
BACKGROUND = "#f6f6f2"


def frame_step(rate_hz: float, ticks: int) -> int:
    """Controller ticks per animation frame, so that every frame is a logged tick: the whole
    number nearest rate/FRAME_RATE_HZ (≥ 1), or more where `ticks` would give over
    MAX_FRAMES frames."""
    return max(1, round(rate_hz / FRAME_RATE_HZ), int(np.ceil(ticks / MAX_FRAMES)))


def series(values: np.ndarray, scale: float) -> dict:
    """`values` (row-major) as whole multiples of `scale` for the page's JSON, null where not
    finite."""
    flat = np.asarray(values, dtype=float).ravel() / scale
    known = np.isfinite(flat)
    whole = np.where(known, np.rint(flat), 0.0).astype(np.int64).tolist()
    return {"scale": scale, "values": [w if k else None
                                       for w, k in zip(whole, known.tolist(), strict=True)]}


def belt_travel(time_s: np.ndarray, sole_x: np.ndarray, load_n: np.ndarray) -> np.ndarray:
    """How far the belt has moved (m, world x) at each frame, from the feet on it: between two
    frames it moves as the feet's soles (`sole_x`, frames × feet, m) do, weighted by their
    vertical load (`load_n`, N: the loaded foot rides on the belt); with no foot loaded, on
    at the speed it last had."""
    speed = np.diff(sole_x, axis=0) / np.diff(time_s)[:, None]
    weight = np.clip(load_n[1:], 0.0, None)
    total = weight.sum(axis=1)
    known = total > 0
    belt = np.where(known, (weight * speed).sum(axis=1) / np.where(known, total, 1.0), 0.0)
    held = np.maximum.accumulate(np.where(known, np.arange(len(belt)), -1))
    belt = np.where(held >= 0, belt[np.maximum(held, 0)], 0.0)
    return np.concatenate([[0.0], np.cumsum(belt * np.diff(time_s))])


def _points(view: SideView, ticks: Ticks, frames: np.ndarray, walking: bool
            ) -> tuple[np.ndarray, np.ndarray | None]:
    """Every point of the scene at each frame (frames × points × 2, m) and, on the treadmill,
    the belt's travel (m) at each frame (None without ground reactions)."""
    body = ticks.body[frames] if walking else None
    actual = view.positions(ticks.q[frames], body)
    points = view.place(actual, view.positions(ticks.q_ref[frames], body))
    if not walking or ticks.grf is None:
        return points, None
    soles = np.column_stack([view.place(actual, points=sole)[:, :, 0].mean(axis=1)
                             for sole in view.soles])
    return points, belt_travel(ticks.time[frames], soles,
                               ticks.grf[frames][:, GROUND_REACTIONS.vertical])


def _bounds(view: SideView, points: np.ndarray) -> list[float]:
    """The view's extent (m: x from, to, z from, to): the walker's reach over the run, each
    point with its shape's radius or half width (the belt left out), and a margin."""
    reach = np.full(len(view.points), np.nan)
    for s in view.shapes:
        if s.layer != "belt":
            reach[list(s.points)] = s.size_m if s.kind in ("disc", "marker") else s.size_m / 2
    walker = np.flatnonzero(np.isfinite(reach))
    xz, pad = points[:, walker].reshape(-1, 2), np.tile(reach[walker], len(points))
    known = np.isfinite(xz).all(axis=1)
    if not known.any():
        return [-1.0, 1.0, 0.0, 1.2]  # no known posture: about where the walker would be
    low = (xz[known] - pad[known, None]).min(axis=0) - MARGIN_M
    high = (xz[known] + pad[known, None]).max(axis=0) + MARGIN_M
    return [round(float(v), 3) for v in (low[0], high[0], low[1], high[1])]


def _shape_data(view: SideView) -> list[dict]:
    """The shapes for the page, in drawing order."""
    return [{"name": s.name, "kind": s.kind, "layer": s.layer, "side": s.side,
             "points": list(s.points), "size_m": round(s.size_m, 4),
             "rgba": [round(c, 3) for c in s.rgba], "channel": s.channel} for s in view.shapes]


def _labels(ticks: Ticks, loaded: LoadedScenario, walking: bool, frames: int,
            rate_hz: float) -> dict:
    """The page's words: title, subtitle, names, and whether the run was simulated (a rig
    session's ticks have no simulated physics)."""
    s = loaded.scenario
    simulated = ticks.human_torque is not None
    where = ("on the treadmill" if walking
             else f"suspended, the pelvis held {PELVIS_HEIGHT_M:.2f} m up")
    return {"title": f"{s.name} · {s.controller.variant}",
            "subtitle": f"{'simulated' if simulated else 'rig session'}, subject "
                        f"{loaded.subject.name}, {where}; {frames} frames at {rate_hz:g} "
                        "per second",
            "simulated": simulated,
            "behaviours": [b.name for b in s.human.behaviours],
            "total_cycles": loaded.total_cycles if simulated else None,
            "joints": [name.replace("_", " ") for name in JOINT_NAMES],
            "channels": list(s.channels), "legs": list(LEGS), "phases": list(PHASES),
            "far_side": FAR_SIDE}


def page_data(ticks: Ticks, loaded: LoadedScenario) -> dict:
    """Everything the page draws and shows, at every frame_step-th tick."""
    rate = loaded.scenario.controller.rate_hz
    step = frame_step(rate, len(ticks.time))
    frames = np.arange(0, len(ticks.time), step)
    walking = not loaded.scenario.treadmill.suspended and ticks.body is not None
    view = SideView(loaded, walking)
    points, travel = _points(view, ticks, frames, walking)
    rounded = np.rint(points / POINT_M)
    moving = np.flatnonzero(np.any(rounded != rounded[:1], axis=(0, 2)))  # (NaN ≠ NaN)
    muscles = [loaded.subject.muscles[c] for c in loaded.scenario.channels]
    pw = ticks.pulse_width[frames]
    return {
        **_labels(ticks, loaded, walking, len(frames), rate / step),
        "time": series(ticks.time[frames], 1e-3),
        "shapes": _shape_data(view),
        "base": series(points[0], POINT_M),
        "moving": moving.tolist(),
        "frames": series(points[:, moving], POINT_M),
        "bounds_m": _bounds(view, points),
        "exo_torque": series(ticks.exo_torque[frames], 0.1),
        "err": series(ticks.err[frames], 1e-4),
        "pulse_width": series(pw * 1e-6, 1e-6),
        "excitation": series(excitations(pw, np.array([m.u_thr_us for m in muscles]),
                                         np.array([m.u_sat_us for m in muscles])), 0.01),
        "phase": series(ticks.phase[frames], 1),
        "cycle": series(ticks.cycle[frames], 1),
        "behaviour": ticks.behaviour[frames].astype(int).tolist(),
        "belt": None if travel is None else series(travel, POINT_M),
        "colours": {"off": OFF_RGB.tolist(), "threshold": THRESHOLD_RGB.tolist(),
                    "saturation": SATURATION_RGB.tolist(), "reference": REFERENCE_RGB.tolist(),
                    "background": BACKGROUND},
    }


def write_animation(out: Path, ticks: Ticks, loaded: LoadedScenario) -> tuple[Path, float]:
    """Write out/animation.html from a run's ticks; returns its path and the wall time (s)."""
    started = time.perf_counter()
    path = out / ANIMATION_FILE
    path.write_text(page_html(page_data(ticks, loaded)), encoding="utf-8")
    return path, time.perf_counter() - started
