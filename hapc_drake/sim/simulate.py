"""Assemble station + controller for a scenario, simulate it with progress, and return the
100 Hz logs (pure data; writing files and figures is elsewhere)."""

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput, Multiplexer

from hapc_drake.body.plant import apply_integrator
from hapc_drake.config.scenario import LoadedScenario
from hapc_drake.controller import connect_station, make_controller
from hapc_drake.ports import JOINT_NAMES
from hapc_drake.sim.errors import SimulationDivergedError
from hapc_drake.sim.human import CYCLE, PHASE
from hapc_drake.sim.run_log import RunLog
from hapc_drake.sim.station import make_sim_station, start_on_intention

LOGGED_CONTROLLER = ("tracking", "gait", "exo.telemetry", "fes.telemetry", "fes.fitness",
                     "r_fesb", "exo.torque", "fes.pulse_width")
LOGGED_STATION = ("sim.human_state", "sim.true_muscle_state", "sim.human_torque",
                  "sim.fes_torque", "sim.ground_reactions", "sim.body_state")
DIVERGED_RAD = math.pi  # no hip or knee of a walking leg gets half a turn from upright


def check_joints(q: np.ndarray, t: float, scenario_file: object) -> None:
    """Raise SimulationDivergedError if a joint angle (rad) is not finite or beyond DIVERGED_RAD."""
    if np.all(np.isfinite(q)) and np.max(np.abs(q)) <= DIVERGED_RAD:
        return
    worst = int(np.argmax(np.where(np.isfinite(q), np.abs(q), np.inf)))
    raise SimulationDivergedError(
        f"{scenario_file}: the simulation diverged at t = {t:.2f} s ({JOINT_NAMES[worst]} at "
        f"{np.rad2deg(q[worst]):.0f}°); nothing was written. Check the human's gains and "
        "period and the plant's time step")


def intended_angles(human, states: np.ndarray) -> np.ndarray:
    """The joint angles (rad) the simulated patient intended on each logged tick: their own
    trajectory at the phase and cycle of the state before the tick (a logged row is the state
    after it)."""
    before = np.vstack([states[:1], states[:-1]])
    return human.intended_q(before[:, PHASE], before[:, CYCLE].astype(int))


@dataclass
class Assembled:
    """The whole diagram with handles to its parts and loggers."""

    diagram: Diagram
    station: Diagram
    controller: Diagram
    logger: object  # VectorLogSink of all logged ports, multiplexed
    layout: dict[str, slice]  # each logged port's rows in the logger's vector


# Adds a live view to the diagram being built: (builder, station, controller) → None. The caller
# who draws it (hapc simulate --meshcat: animation.live.add_live_view) hands it in, so the
# simulation does not import the animation above it.
LiveView = Callable[[DiagramBuilder, Diagram, Diagram], None]


def assemble(loaded: LoadedScenario, live_view: LiveView | None = None) -> Assembled:
    """Station and controller wired by port name, with a 100 Hz logger on the telemetry (and,
    with `live_view`, the live view on it)."""
    builder = DiagramBuilder()
    station = builder.AddNamedSystem("station", make_sim_station(loaded))
    controller = builder.AddNamedSystem("controller", make_controller(loaded))
    connect_station(builder, station, controller)
    if live_view is not None:
        live_view(builder, station, controller)
    period = 1.0 / loaded.scenario.controller.rate_hz
    ports = [system.GetOutputPort(name) for system, names in
             ((controller, LOGGED_CONTROLLER), (station, LOGGED_STATION)) for name in names]
    # One logger on a multiplexer of every logged port: one publish event per tick.
    mux = builder.AddNamedSystem("telemetry", Multiplexer([p.size() for p in ports]))
    for i, port in enumerate(ports):
        builder.Connect(port, mux.get_input_port(i))
    logger = LogVectorOutput(mux.get_output_port(), builder, period)
    layout = {}
    start = 0
    for name, port in zip((*LOGGED_CONTROLLER, *LOGGED_STATION), ports, strict=True):
        layout[name] = slice(start, start + port.size())
        start += port.size()
    diagram = builder.Build()
    return Assembled(diagram, station, controller, logger, layout)


ProgressCallback = Callable[[float, float], None]  # (fraction done, wall seconds so far)


def run_duration(loaded: LoadedScenario, schedule_duration: float,
                 duration_s: float | None = None) -> float:
    """Seconds to simulate: `duration_s`, else the scenario's `duration_s`, else all the human's
    cycles."""
    if duration_s is not None:
        return duration_s
    return loaded.scenario.duration_s or schedule_duration


def simulate(loaded: LoadedScenario, duration_s: float | None = None,
             on_progress: ProgressCallback | None = None,
             live_view: LiveView | None = None) -> RunLog:
    """Run the scenario (see `run_duration`) and return the logs; wall_s has 'build'
    (diagram and first tick: startup), 'simulate' and 'simulated' (s). With `live_view` (see
    `assemble`), drawn live at real time (1 simulated second per second, so it can be watched)."""
    loaded.check_simulated_duration(duration_s)
    t0 = time.perf_counter()
    parts = assemble(loaded, live_view)
    human = parts.station.GetSubsystemByName("human")
    end = run_duration(loaded, human.schedule.duration, duration_s)
    simulator = Simulator(parts.diagram)
    apply_integrator(simulator, loaded.scenario.plant)
    if live_view is not None:  # after the integrator's config, which sets a rate of its own
        simulator.set_target_realtime_rate(1.0)
    context = simulator.get_mutable_context()
    start_on_intention(parts.station, context)
    simulator.Initialize()
    # The first tick loads the numba-compiled kernels from their disk cache (startup).
    simulator.AdvanceTo(min(end, 1.0 / loaded.scenario.controller.rate_hz))
    t1 = time.perf_counter()
    chunk = max(1.0, end / 100)
    t = simulator.get_context().get_time()
    joints = parts.station.GetOutputPort("joint.position")
    station_context = parts.station.GetMyContextFromRoot(context)
    while t < end - 1e-9:
        t = min(end, t + chunk)
        try:
            simulator.AdvanceTo(t)
        except RuntimeError as err:  # the plant's solver gave up: a diverged state
            raise SimulationDivergedError(f"{loaded.scenario_file}: the simulation failed near t = "
                                     f"{t:.2f} s ({err}); nothing was written") from None
        check_joints(joints.Eval(station_context), t, loaded.scenario_file)
        if on_progress is not None:
            on_progress(t / end, time.perf_counter() - t1)
    t2 = time.perf_counter()
    log = parts.logger.FindLog(context)
    data = log.data()
    signals = {name: data[rows].T.copy() for name, rows in parts.layout.items()}
    signals["sim.intended_q"] = intended_angles(human, signals["sim.human_state"])
    return RunLog(time=log.sample_times().copy(), signals=signals,
                  wall_s={"build": t1 - t0, "simulate": t2 - t1, "simulated": end})
