"""The walker seen side-on from its right, as 2-D shapes for animation.html: the plant's own
visual geometry (the human segments, the H3's links, the treadmill's deck) projected on the
sagittal plane (world x forward, z up), the stimulated muscles as polylines through their path
points (`scene.muscle_paths`), the reference posture's knee and ankle as markers; and where
every point of them is at given plant positions."""

from dataclasses import dataclass

import numpy as np
from pydrake.geometry import Box, Cylinder, GeometryId, SceneGraphInspector, Sphere
from pydrake.math import RigidTransform
from pydrake.multibody.tree import BodyIndex, RigidBody
from pydrake.systems.framework import DiagramBuilder

from hapc_drake.animation.scene import ankle_in_tibia, muscle_paths
from hapc_drake.body.plant import add_leg_plant, joint_index_maps
from hapc_drake.body.treadmill import FOOT_BODIES, treadmill_parts
from hapc_drake.config.scenario import LoadedScenario, PlantConfig
from hapc_drake.config.subject import channel_side
from hapc_drake.sim.ground_reactions import BODY_STATE

FAR_SIDE = "left"  # seen from the walker's right, its left leg is behind
SIDES = ("", "left", "right")  # drawn in this order: the centre (pelvis, deck), far, near ...
LAYERS = ("belt", "bone", "exo", "muscle", "reference")  # ... and within a side in this order
MUSCLE_WIDTH_M = 0.016
MARKER_RADIUS_M = 0.022
TIBIAS = {"right": "tibia_r", "left": "tibia_l"}  # per leg: the body its markers are on
DRAWN_STEP_S = 0.01  # the drawn plant is never stepped; a discrete one takes the treadmill
LATERAL = 0.7  # a cylinder whose axis is this much along the world's y is seen end-on


@dataclass(frozen=True)
class Shape:
    """One drawn thing: `kind` is rod (two points, `size_m` its width), disc (one point, its
    radius), polygon, line (a muscle's polyline, its width) or marker (one point, its radius);
    `points` index the scene's points; `channel` is a muscle's."""

    name: str
    kind: str
    layer: str
    side: str
    points: tuple[int, ...]
    size_m: float
    rgba: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0)
    channel: int | None = None


@dataclass(frozen=True)
class _Point:
    """A drawn point: the body it is fixed in, where in that body (m), and whether it is at the
    reference posture q_ref rather than at the walker's."""

    body: RigidBody
    at: np.ndarray
    reference: bool = False


def _side(name: str) -> str:
    """The leg a body or channel of that name belongs to ('' for neither)."""
    return {"_r": "right", "_l": "left"}.get(name[-2:], "")


def _layer(body: RigidBody) -> str:
    """The layer of a body's visual geometry: the deck (the world's), an H3 link, a segment."""
    if body.index() == BodyIndex(0):
        return "belt"
    return "exo" if body.name().startswith("exo_") else "bone"


def _colour(inspector: SceneGraphInspector, geometry: GeometryId
            ) -> tuple[float, float, float, float]:
    """A visual geometry's diffuse colour (RGBA; grey if it has none)."""
    props = inspector.GetIllustrationProperties(geometry)
    if props is None or not props.HasProperty("phong", "diffuse"):
        return (0.5, 0.5, 0.5, 1.0)
    return tuple(float(c) for c in props.GetProperty("phong", "diffuse").rgba)


def _box_face(box: Box, X_BG: RigidTransform, X_WB: RigidTransform) -> list[np.ndarray]:
    """A box's four corners (in its body's frame) on the face seen from the side: the two of
    its axes least along the world's y span it."""
    R_WG = (X_WB @ X_BG).rotation().matrix()
    depth = int(np.argmax(np.abs(R_WG[1])))
    a, b = (X_BG.rotation().matrix()[:, i] * box.size()[i] / 2 for i in range(3) if i != depth)
    return [X_BG.translation() + sa * a + sb * b
            for sa, sb in ((-1, -1), (1, -1), (1, 1), (-1, 1))]


class SideView:
    """A run's scene seen from the walker's right: `shapes` in drawing order and `points`
    placed by `place` (world x and z, m) from plant positions (`positions`)."""

    def __init__(self, loaded: LoadedScenario, walking: bool) -> None:
        """The subject's plant (on the treadmill when `walking`) and the scene's shapes."""
        builder = DiagramBuilder()
        self.plant = add_leg_plant(builder, loaded.subject, PlantConfig(time_step_s=DRAWN_STEP_S),
                                   loaded.scenario.treadmill if walking else None)
        self.context = self.plant.CreateDefaultContext()
        self.parts = (treadmill_parts(self.plant, self.plant.GetBodyByName(
            "pelvis").model_instance()) if walking else None)
        inspector = builder.GetSubsystemByName("scene_graph").model_inspector()
        self.points: list[_Point] = []
        shapes = self._geometry(inspector) + self._muscles(loaded) + self._markers(loaded)
        self.shapes = sorted(shapes, key=lambda s: (SIDES.index(s.side), LAYERS.index(s.layer)))
        self.soles = [[_Point(foot, inspector.GetPoseInFrame(g).translation())
                       for g in self.plant.GetCollisionGeometriesForBody(foot)]
                      for foot in map(self.plant.GetBodyByName, FOOT_BODIES if walking else ())]

    def _add(self, body: RigidBody, points, reference: bool = False) -> tuple[int, ...]:
        """Add points fixed in `body` (m, its frame); their indices."""
        start = len(self.points)
        self.points += [_Point(body, np.asarray(p, dtype=float), reference) for p in points]
        return tuple(range(start, len(self.points)))

    def _geometry(self, inspector: SceneGraphInspector) -> list[Shape]:
        """The plant's visual geometry as shapes: a cylinder seen from its side as a rod, one
        seen end-on (the pelvis) or a sphere as a disc, a box as its side face; other shapes
        (meshes) are not drawn."""
        shapes = []
        for i in range(self.plant.num_bodies()):
            body = self.plant.get_body(BodyIndex(i))
            X_WB = self.plant.EvalBodyPoseInWorld(self.context, body)
            for g in self.plant.GetVisualGeometriesForBody(body):
                shape, X_BG = inspector.GetShape(g), inspector.GetPoseInFrame(g)
                common = {"name": inspector.GetName(g).split("::")[-1], "layer": _layer(body),
                          "side": _side(body.name()), "rgba": _colour(inspector, g)}
                axis = X_BG.rotation().matrix()[:, 2]
                if isinstance(shape, Cylinder) and abs((X_WB.rotation() @ axis)[1]) < LATERAL:
                    half = axis * shape.length() / 2
                    ends = (X_BG.translation() - half, X_BG.translation() + half)
                    shapes.append(Shape(kind="rod", points=self._add(body, ends),
                                        size_m=2 * shape.radius(), **common))
                elif isinstance(shape, Cylinder | Sphere):
                    shapes.append(Shape(kind="disc", points=self._add(body, [X_BG.translation()]),
                                        size_m=shape.radius(), **common))
                elif isinstance(shape, Box):
                    shapes.append(Shape(kind="polygon", size_m=0.0, points=self._add(
                        body, _box_face(shape, X_BG, X_WB)), **common))
        return shapes

    def _muscles(self, loaded: LoadedScenario) -> list[Shape]:
        """Each channel's muscle as a line through its path points, in channel order."""
        shapes = []
        for channel, muscle in enumerate(muscle_paths(loaded)):
            points = []
            for body, point in zip(muscle.bodies, muscle.points, strict=True):
                points += self._add(self.plant.GetBodyByName(body), [point])
            shapes.append(Shape(muscle.channel, "line", "muscle", channel_side(muscle.channel),
                                tuple(points), MUSCLE_WIDTH_M, channel=channel))
        return shapes

    def _markers(self, loaded: LoadedScenario) -> list[Shape]:
        """Per leg, markers where the reference posture puts the knee and the ankle."""
        ankle = ankle_in_tibia(loaded)
        return [Shape(f"reference {leg} {joint}", "marker", "reference", leg,
                      self._add(self.plant.GetBodyByName(tibia), [point], reference=True),
                      MARKER_RADIUS_M)
                for leg, tibia in TIBIAS.items()
                for joint, point in (("knee", np.zeros(3)), ("ankle", ankle))]

    def positions(self, joints: np.ndarray, body: np.ndarray | None) -> np.ndarray:
        """Plant positions (rows × positions) from joint angles (rad, rows × 4, joint order)
        and, on the treadmill, the station's body state (the pelvis height, the ankles; the
        belt at 0)."""
        q = np.zeros((len(joints), self.plant.num_positions()))
        q[:, joint_index_maps(self.plant)[0]] = joints
        if self.parts is not None:
            q[:, self.parts.rail_q] = body[:, BODY_STATE.index("pelvis_height")]
            q[:, self.parts.ankle_q] = body[:, BODY_STATE.ankle]
        return q

    def place(self, actual: np.ndarray, reference: np.ndarray | None = None,
              points: list[_Point] | None = None) -> np.ndarray:
        """World x and z (m, rows × points × 2) of `points` (default: the scene's) at each row
        of plant positions: `actual` for the walker's points, `reference` for the reference
        posture's."""
        points = self.points if points is None else points
        groups: dict[tuple[bool, int], list[int]] = {}
        for i, p in enumerate(points):
            groups.setdefault((p.reference, int(p.body.index())), []).append(i)
        local = {key: np.column_stack([[points[i].at for i in rows], np.ones(len(rows))])
                 for key, rows in groups.items()}
        bodies = {key: self.plant.get_body(BodyIndex(key[1])) for key in groups}
        out = np.empty((len(actual), len(points), 2))
        for f in range(len(actual)):
            for posture, q in ((False, actual), (True, reference)):
                if q is None:
                    continue
                self.plant.SetPositions(self.context, q[f])
                for key, rows in groups.items():
                    if key[0] == posture:
                        X = self.plant.EvalBodyPoseInWorld(self.context, bodies[key])
                        out[f, rows] = (local[key] @ X.GetAsMatrix34().T)[:, [0, 2]]
        return out
