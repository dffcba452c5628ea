"""The live view's scene (`hapc simulate --meshcat`) of `scene.py` on a Meshcat: each muscle's
segments as thin cylinders (the ones within one body ride on that body's frame, the ones
between two bodies are stretched between them every frame), the reference markers as spheres,
and the camera looking at the walker from its right. Drawn from joint angles."""

import logging
from dataclasses import dataclass

import numpy as np
from pydrake.geometry import Cylinder, Meshcat, MeshcatParams, Rgba, Sphere
from pydrake.math import RigidTransform

from hapc_drake.animation.scene import (
    OFF_RGB,
    ankle_in_tibia,
    muscle_paths,
    segment_pose,
    stimulation_rgb,
)
from hapc_drake.body.plant import PELVIS_HEIGHT_M, model_for_computations
from hapc_drake.config.scenario import LoadedScenario

ROOT = "/hapc"  # our objects' branch of the Meshcat scene tree
MUSCLE_RADIUS_M = 0.012
MARKER_RADIUS_M = 0.03
MARKER_RGBA = Rgba(0.1, 0.75, 0.2, 0.9)  # the reference posture's knee and ankle
TIBIAS = {"right": "tibia_r", "left": "tibia_l"}  # per leg: the body its markers are on
CAMERA_M = (0.8, -1.4, 0.9)  # front right of the walker (it faces +x; its right is −y), above
TARGET_M = (0.0, 0.0, 0.55)  # about the knees (the pelvis is held 1 m above the ground)


def quiet_meshcat(params: MeshcatParams) -> Meshcat:
    """A Meshcat server that does not log its own 'listening' line (the command says what it
    needs to: the live view's URL)."""
    drake_log = logging.getLogger("drake")
    level = drake_log.level
    drake_log.setLevel(logging.WARNING)
    try:
        return Meshcat(params)
    finally:
        drake_log.setLevel(level)


@dataclass(frozen=True)
class _Span:
    """A muscle segment between two bodies: its path, and its ends (body, point in the body)."""

    path: str
    start: tuple[str, np.ndarray]
    end: tuple[str, np.ndarray]


class Overlay:
    """A run's muscles and reference markers on `meshcat`, drawn by `draw` from the joints."""

    def __init__(self, meshcat: Meshcat, loaded: LoadedScenario) -> None:
        """Add the objects (muscles grey, markers green) and aim the camera."""
        self.meshcat = meshcat
        self.plant, self.context = model_for_computations(loaded.subject)
        muscles = [loaded.subject.muscles[c] for c in loaded.scenario.channels]
        self.u_thr = np.array([m.u_thr_us for m in muscles])
        self.u_sat = np.array([m.u_sat_us for m in muscles])
        self.ankle = ankle_in_tibia(loaded)
        self.segments: list[list[str]] = []  # per channel: the paths of its segments
        self.spans: list[_Span] = []
        carriers: set[str] = set()  # the bodies that carry a segment
        grey = Rgba(*OFF_RGB, 1.0)
        for muscle in muscle_paths(loaded):
            paths = []
            for i in range(len(muscle.bodies) - 1):
                (a, b), (p, r) = muscle.bodies[i:i + 2], muscle.points[i:i + 2]
                path = f"{ROOT}/{a if a == b else 'world'}/{muscle.channel}_{i}"
                meshcat.SetObject(path, Cylinder(MUSCLE_RADIUS_M, 1.0), grey)
                if a == b:  # fixed in its body: placed once
                    carriers.add(a)
                    pose, length = segment_pose(p, r)
                    meshcat.SetTransform(path, pose)
                    meshcat.SetProperty(path, "scale", [1.0, 1.0, length])
                else:
                    self.spans.append(_Span(path, (a, p), (b, r)))
                paths.append(path)
            self.segments.append(paths)
        for leg in TIBIAS:
            for joint in ("knee", "ankle"):
                meshcat.SetObject(f"{ROOT}/reference/{leg}_{joint}", Sphere(MARKER_RADIUS_M),
                                  MARKER_RGBA)
        # The carriers welded to the world (the pelvis) are placed once, the others each frame.
        for name, pose in self._poses(np.zeros(self.plant.num_positions()), carriers).items():
            meshcat.SetTransform(f"{ROOT}/{name}", pose)
        # on the treadmill the pelvis rides up and down: every carrier moves
        self.walking = not loaded.scenario.treadmill.suspended
        self.moving = sorted(b for b in carriers if self.walking
                             or not self.plant.IsAnchored(self.plant.GetBodyByName(b)))
        ends = {body for span in self.spans for body, _ in (span.start, span.end)}
        self.needed = sorted({*self.moving, *ends, *TIBIAS.values()})  # the bodies `draw` reads
        meshcat.SetCameraPose(np.array(CAMERA_M), np.array(TARGET_M))

    def colours(self, pulse_width: np.ndarray) -> np.ndarray:
        """The muscles' colours (… × k × 3) for pulse widths (µs, … × k)."""
        return stimulation_rgb(pulse_width, self.u_thr, self.u_sat)

    def _poses(self, q: np.ndarray, bodies, pelvis_height_m: float = PELVIS_HEIGHT_M
               ) -> dict[str, RigidTransform]:
        """The world pose of each of `bodies` at joint angles q (rad, joint order), the pelvis
        at `pelvis_height_m` (the suspended leg's frame height unless given)."""
        self.plant.SetPositions(self.context, q)
        lift = RigidTransform([0.0, 0.0, pelvis_height_m - PELVIS_HEIGHT_M])
        return {b: lift @ self.plant.EvalBodyPoseInWorld(self.context,
                                                         self.plant.GetBodyByName(b))
                for b in bodies}

    def draw(self, q: np.ndarray, q_ref: np.ndarray, colours: dict[int, np.ndarray],
             pelvis_height_m: float = PELVIS_HEIGHT_M) -> None:
        """Draw the walker's muscles at joint angles q and the reference posture q_ref (rad,
        joint order), the pelvis at `pelvis_height_m` (on the treadmill), and colour the
        channels in `colours` (channel index → RGB; the others keep theirs)."""
        X = self._poses(q, self.needed, pelvis_height_m)
        for body in self.moving:
            self.meshcat.SetTransform(f"{ROOT}/{body}", X[body])
        for span in self.spans:
            pose, length = segment_pose(X[span.start[0]] @ span.start[1],
                                        X[span.end[0]] @ span.end[1])
            self.meshcat.SetTransform(span.path, pose)
            self.meshcat.SetProperty(span.path, "scale", [1.0, 1.0, length])
        for m, rgb in colours.items():
            for path in self.segments[m]:
                self.meshcat.SetProperty(f"{path}/<object>", "color", [*rgb, 1.0])
        X = self._poses(q_ref, TIBIAS.values(), pelvis_height_m)
        for leg, tibia in TIBIAS.items():
            for joint, point in (("knee", np.zeros(3)), ("ankle", self.ankle)):
                self.meshcat.SetProperty(f"{ROOT}/reference/{leg}_{joint}", "position",
                                         list(X[tibia] @ point))  # a sphere: no turn
