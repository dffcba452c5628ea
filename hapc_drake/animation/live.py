"""`hapc simulate --meshcat`: the run live in Drake's Meshcat. A MeshcatVisualizer on the
station's scene graph draws the plant; a publishing LeafSystem draws the muscles (coloured by
the commanded pulse widths) and the reference markers from the controller's telemetry."""

import numpy as np
from pydrake.geometry import Meshcat, MeshcatParams, MeshcatVisualizer, MeshcatVisualizerParams
from pydrake.systems.framework import Diagram, DiagramBuilder, LeafSystem

from hapc_drake.agents.path_tracker import TRACKING
from hapc_drake.animation.overlay import Overlay, quiet_meshcat
from hapc_drake.animation.recording import FRAME_RATE_HZ
from hapc_drake.config.scenario import LoadedScenario
from hapc_drake.ports import N_JOINTS
from hapc_drake.sim.ground_reactions import BODY_STATE


def live_meshcat() -> Meshcat:
    """A Meshcat server for the live view on this machine (localhost, the first free port
    from 7000); the command prints its URL."""
    return quiet_meshcat(MeshcatParams(host="localhost"))


class LiveOverlay(LeafSystem):
    """Inputs joint.position (rad, 4), tracking (the controller's, layout TRACKING),
    fes.pulse_width (µs, k) and body (the station's sim.body_state: the pelvis height first);
    draws the `Overlay` on a Meshcat at `period_s`, each muscle's colour only when it
    changes."""

    def __init__(self, meshcat: Meshcat, loaded: LoadedScenario, period_s: float) -> None:
        """Add the overlay's objects to `meshcat`."""
        super().__init__()
        self.overlay = Overlay(meshcat, loaded)
        self._q = self.DeclareVectorInputPort("joint.position", N_JOINTS)
        self._tracking = self.DeclareVectorInputPort("tracking", TRACKING.size)
        self._pw = self.DeclareVectorInputPort("fes.pulse_width", len(loaded.scenario.channels))
        self._body = self.DeclareVectorInputPort("body", BODY_STATE.size)
        self._shown = np.full((len(loaded.scenario.channels), 3), np.nan)  # colours drawn
        self.DeclarePeriodicPublishEvent(period_s, 0.0, self._draw)

    def _draw(self, context) -> None:
        colours = self.overlay.colours(self._pw.Eval(context))
        changed = np.flatnonzero(np.any(colours != self._shown, axis=1))
        self._shown[changed] = colours[changed]
        q_ref = self._tracking.Eval(context)[TRACKING.ref]
        self.overlay.draw(self._q.Eval(context), q_ref, {m: colours[m] for m in changed},
                          pelvis_height_m=self._body.Eval(context)[BODY_STATE.index(
                              "pelvis_height")])


def add_live_view(builder: DiagramBuilder, station: Diagram, controller: Diagram,
                  loaded: LoadedScenario, meshcat: Meshcat) -> None:
    """Draw the simulation on `meshcat`: the plant from the station's `sim.geometry_query`,
    the overlay from its joints and the controller's reference point and pulse widths."""
    period = 1.0 / FRAME_RATE_HZ
    MeshcatVisualizer.AddToBuilder(builder, station.GetOutputPort("sim.geometry_query"), meshcat,
                                   MeshcatVisualizerParams(publish_period=period, prefix="walker"))
    overlay = builder.AddNamedSystem("live_overlay", LiveOverlay(meshcat, loaded, period))
    builder.Connect(station.GetOutputPort("joint.position"), overlay.GetInputPort("joint.position"))
    builder.Connect(station.GetOutputPort("sim.body_state"), overlay.GetInputPort("body"))
    for name in ("tracking", "fes.pulse_width"):
        builder.Connect(controller.GetOutputPort(name), overlay.GetInputPort(name))
