"""animation.html: a run's logged ticks as a Meshcat recording in one self-contained HTML file
(Meshcat's viewer and the recording inlined; no server, no remote script), with the viewer's
playback controls. The plant's visual geometry goes through SceneGraph and MeshcatVisualizer;
the muscles and markers through `Overlay`. A private Meshcat server runs while it is written
and is gone afterwards."""

import gc
import math
import time
from pathlib import Path

import numpy as np
from pydrake.geometry import Meshcat, MeshcatParams, MeshcatVisualizer, MeshcatVisualizerParams
from pydrake.systems.framework import DiagramBuilder

from hapc_drake.animation import ANIMATION_FILE
from hapc_drake.animation.overlay import Overlay, quiet_meshcat
from hapc_drake.body.plant import add_leg_plant, joint_index_maps
from hapc_drake.body.treadmill import treadmill_parts
from hapc_drake.config.scenario import LoadedScenario, PlantConfig
from hapc_drake.results.ticks import Ticks
from hapc_drake.sim.ground_reactions import BODY_STATE

FRAME_RATE_HZ = 25.0  # the recording's frames; the viewer interpolates between them
MAX_FRAMES = 7500  # 5 minutes at 25 Hz (~30 MB); a longer run gets fewer frames per second


def frame_step(rate_hz: float, ticks: int) -> int:
    """Controller ticks per animation frame, so that every frame is a logged tick: the whole
    number nearest rate/FRAME_RATE_HZ (≥ 1), or more where `ticks` would give over
    MAX_FRAMES frames."""
    return max(1, round(rate_hz / FRAME_RATE_HZ), math.ceil(ticks / MAX_FRAMES))


def keyframes(values: np.ndarray) -> np.ndarray:
    """Which frames of each track (`values`: frames × tracks × values) a linearly interpolated
    track needs to reproduce every frame (frames × tracks): the first and the last, and both
    ends of each run of equal frames."""
    changed = np.any(values[1:] != values[:-1], axis=-1)
    keep = np.ones(values.shape[:2], dtype=bool)
    keep[1:-1] = changed[:-1] | changed[1:]
    return keep


DRAWN_STEP_S = 0.01  # the drawn plant is never stepped; a discrete one takes the treadmill


def drawn_positions(plant, ticks: Ticks, frames: np.ndarray, walking: bool) -> np.ndarray:
    """The plant's positions at the ticks `frames` (frames × positions): the joints, and on
    the treadmill the pelvis height and the ankles (the belt, whose pattern is not drawn, at
    0)."""
    if not walking:
        return ticks.q[frames]
    q = np.zeros((len(frames), plant.num_positions()))
    q[:, joint_index_maps(plant)[0]] = ticks.q[frames]
    parts = treadmill_parts(plant, plant.GetBodyByName("pelvis").model_instance())
    q[:, parts.rail_q] = ticks.body[frames, BODY_STATE.index("pelvis_height")]
    q[:, parts.ankle_q] = ticks.body[frames][:, BODY_STATE.ankle]
    return q


def record_html(meshcat: Meshcat, ticks: Ticks, loaded: LoadedScenario) -> str:
    """The run as a recording on `meshcat`, returned as its self-contained HTML."""
    step = frame_step(loaded.scenario.controller.rate_hz, len(ticks.time))
    period = step / loaded.scenario.controller.rate_hz
    builder = DiagramBuilder()
    walking = not loaded.scenario.treadmill.suspended and ticks.body is not None
    plant = add_leg_plant(builder, loaded.subject, PlantConfig(time_step_s=DRAWN_STEP_S),
                          loaded.scenario.treadmill if walking else None)
    visualizer = MeshcatVisualizer.AddToBuilder(
        builder, builder.GetSubsystemByName("scene_graph"), meshcat,
        MeshcatVisualizerParams(publish_period=period, prefix="walker"))
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    plant_context = plant.GetMyContextFromRoot(context)
    visualizer_context = visualizer.GetMyContextFromRoot(context)
    overlay = Overlay(meshcat, loaded)
    frames = np.arange(0, len(ticks.time), step)
    colours = overlay.colours(ticks.pulse_width[frames])
    keep = keyframes(colours)  # a muscle's colour changes only while it is stimulated
    positions = drawn_positions(plant, ticks, frames, walking)
    visualizer.StartRecording(set_transforms_while_recording=False)
    for n, i in enumerate(frames):
        at = (n + 0.5) * period  # the middle of frame n (Meshcat takes the floor of t·rate)
        context.SetTime(at)
        plant.SetPositions(plant_context, positions[n])
        visualizer.ForcedPublish(visualizer_context)
        overlay.draw(ticks.q[i], ticks.q_ref[i],
                     {m: colours[n, m] for m in np.flatnonzero(keep[n])}, at,
                     *((ticks.body[i, BODY_STATE.index("pelvis_height")],) if walking else ()))
    visualizer.StopRecording()
    visualizer.PublishRecording()
    return meshcat.StaticHtml()


def write_animation(out: Path, ticks: Ticks, loaded: LoadedScenario) -> tuple[Path, float]:
    """Write out/animation.html from a run's ticks; returns its path and the wall time (s)."""
    started = time.perf_counter()
    meshcat = quiet_meshcat(MeshcatParams(host="localhost", port=0, show_stats_plot=False))
    html = record_html(meshcat, ticks, loaded)
    del meshcat  # our reference; pydrake's diagram keeps another in a reference cycle ...
    gc.collect()  # ... which only the collector frees: then the server stops
    path = out / ANIMATION_FILE
    path.write_text(html, encoding="utf-8")
    return path, time.perf_counter() - started
