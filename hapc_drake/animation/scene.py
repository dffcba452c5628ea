"""What the animation draws besides the plant's own visual geometry, as pure geometry: each
stimulated muscle as the polyline of its gait10dof18musc path points (OpenSim model by Ajay Seth
et al., CC BY 3.0, via models/muscles_gait1018.yaml), coloured by its excitation, and each leg's
reference posture q_ref as markers at the knee and ankle it would put. A subject with a model of
its own (`hapc model import`) gets that model's points."""

import functools
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pydrake.common.yaml import yaml_load
from pydrake.math import RigidTransform, RotationMatrix

from hapc_drake.body.plant import REFERENCE_HEIGHT_M
from hapc_drake.config.data_files import models_dir
from hapc_drake.config.model_folder import BUNDLED_FILES, MUSCLES_FILE, SEGMENTS_FILE
from hapc_drake.config.scenario import LoadedScenario
from hapc_drake.config.subject import Subject, channel_side
from hapc_drake.laws.activation import excitations

OFF_RGB = np.array([0.6, 0.6, 0.6])  # a channel not stimulated this tick
THRESHOLD_RGB = np.array([1.0, 0.85, 0.0])  # stimulated at threshold (excitation 0)
SATURATION_RGB = np.array([0.85, 0.0, 0.0])  # stimulated at saturation (excitation 1)


@dataclass(frozen=True)
class MusclePath:
    """A stimulated muscle's path: the body of each point (our SDF's link names) and the point
    in that body's frame (m, scaled to the subject)."""

    channel: str
    bodies: tuple[str, ...]
    points: np.ndarray  # (n, 3)


@functools.lru_cache(maxsize=8)
def _model_data(muscles_file: str, segments_file: str) -> tuple[dict, np.ndarray]:
    """The right-leg path points of every model muscle, and the ankle centre in the tibia frame
    (m, as the files give them)."""
    muscles = yaml_load(filename=muscles_file)["muscles"]
    segments = yaml_load(filename=segments_file)
    paths = {name: m["path_points"] for name, m in muscles.items()}
    return paths, np.array(segments["joints"]["ankle_in_tibia_m"])


def _subject_model(subject: Subject) -> tuple[dict, np.ndarray, float]:
    """`_model_data` of the subject's model and the scale of its lengths: an imported model's
    (`hapc model import`) as they are, else the bundled ones scaled by height, as the plant
    is."""
    if subject.model:
        folder, scale = Path(subject.model), 1.0
        files = (folder / MUSCLES_FILE, folder / SEGMENTS_FILE)
    else:
        folder, scale = models_dir(), subject.height_m / REFERENCE_HEIGHT_M
        files = (folder / BUNDLED_FILES[MUSCLES_FILE], folder / BUNDLED_FILES[SEGMENTS_FILE])
    return (*_model_data(*map(str, files)), scale)


def muscle_paths(loaded: LoadedScenario) -> list[MusclePath]:
    """The path of each of the scenario's channels, in channel order: the model muscle's right-leg
    points, mirrored (z → −z, `_r` → `_l` bodies) for a left channel, scaled to the subject."""
    paths, _, scale = _subject_model(loaded.subject)
    result = []
    for channel in loaded.scenario.channels:
        points = paths[loaded.subject.muscles[channel].model_muscle]
        left = channel_side(channel) == "left"
        mirror = np.array([1.0, 1.0, -1.0 if left else 1.0])
        bodies = tuple(p["body"][:-2] + "_l" if left and p["body"].endswith("_r") else p["body"]
                       for p in points)
        xyz = np.array([p["location_m"] for p in points]) * mirror * scale
        result.append(MusclePath(channel, bodies, xyz))
    return result


def ankle_in_tibia(loaded: LoadedScenario) -> np.ndarray:
    """The ankle centre in the tibia frame (m, scaled to the subject)."""
    _, ankle, scale = _subject_model(loaded.subject)
    return ankle * scale


def stimulation_rgb(pulse_width: np.ndarray, u_thr: np.ndarray, u_sat: np.ndarray) -> np.ndarray:
    """Colours (… × k × 3) of pulse widths (µs, … × k): grey when off (0 µs), else from yellow at
    threshold to red at saturation, by the excitation (pw − u_thr)/(u_sat − u_thr)."""
    e = excitations(pulse_width, u_thr, u_sat)[..., None]
    on = (pulse_width > 0)[..., None]
    return np.where(on, THRESHOLD_RGB + e * (SATURATION_RGB - THRESHOLD_RGB), OFF_RGB)


def segment_pose(start: np.ndarray, end: np.ndarray) -> tuple[RigidTransform, float]:
    """The pose of a unit cylinder (axis z, centred) stretched along z by the returned length to
    run from `start` to `end`: at their midpoint, its z axis along end − start."""
    axis = end - start
    length = float(np.linalg.norm(axis))
    rotation = (RotationMatrix.MakeFromOneVector(axis / length, 2) if length > 1e-9
                else RotationMatrix())
    return RigidTransform(rotation, (start + end) / 2), length
