"""Hardware in the loop: the emulated Exo-H3's legs are the simulated subject of the scenario
(plant, human and FES muscles of the simulation station), driven by the torque set-points the
emulator received on the CAN bus and by the pulses the emulated RehaMove3 delivered.

The simulation runs in a process of its own (`LegsProcess`), as the real body is outside the
controller's computer: a plant step that takes long (the solver at a joint limit, ~20 ms now
and then) holds only that process, never the controller's tick or the emulator's status."""

import contextlib
import multiprocessing
import signal
import threading
import time

import numpy as np
from pydrake.systems.analysis import Simulator

from hapc_drake.body.plant import apply_integrator
from hapc_drake.config.scenario import LoadedScenario
from hapc_drake.rig.emulators.exo_h3 import LegsState
from hapc_drake.rig.runner import STOP_SIGNALS
from hapc_drake.sim.human import HUMAN_STATE
from hapc_drake.sim.station import make_sim_station, start_on_intention


class DeliveredPulses:
    """The pulses a stimulator emulator put out, as the widths (µs) each scenario channel is
    receiving now: a channel whose last pulse is older than `hold_s` receives 0."""

    def __init__(self, device_channel: list[int], hold_s: float,
                 clock=time.monotonic):
        self._channel = {d: i for i, d in enumerate(device_channel)}
        self._width = np.zeros(len(device_channel))
        self._when = np.full(len(device_channel), -np.inf)
        self._hold, self._clock = hold_s, clock
        self._lock = threading.Lock()

    def on_pulse(self, device_channel: int, width_us: float, current_ma: float) -> None:
        """The emulator's pulse callback."""
        i = self._channel.get(device_channel)
        if i is not None:
            with self._lock:
                self._width[i], self._when[i] = width_us, self._clock()

    def widths_us(self) -> np.ndarray:
        """What each channel receives now (µs)."""
        with self._lock:
            return np.where(self._clock() - self._when <= self._hold, self._width, 0.0)


class SimulatedLegs:
    """The scenario's simulated subject as legs: one simulation-station step per status period
    (run by `LegsProcess`, which the Exo-H3 emulator uses as its `Legs`).

    Foot switches: both switches of a foot read pressed while the patient's own gait phase
    for that leg is in stance (the left leg half a cycle behind)."""

    def __init__(self, loaded: LoadedScenario):
        self._station = make_sim_station(loaded)
        self._simulator = Simulator(self._station)
        apply_integrator(self._simulator, loaded.scenario.plant)
        self._context = self._simulator.get_mutable_context()
        start_on_intention(self._station, self._context)
        self._station_context = self._station.GetMyContextFromRoot(self._context)
        self._k = len(loaded.scenario.channels)
        self._stance = loaded.scenario.controller.stance_fraction
        self._torque_port = self._station.GetInputPort("exo.torque")
        self._pw_port = self._station.GetInputPort("fes.pulse_width")
        self._torque_port.FixValue(self._station_context, np.zeros(4))
        self._pw_port.FixValue(self._station_context, np.zeros(self._k))
        self._q = self._station.GetOutputPort("joint.position")
        self._v = self._station.GetOutputPort("joint.velocity")
        self._applied = self._station.GetOutputPort("exo.torque_measured")
        self._human = self._station.GetOutputPort("sim.human_state")
        self._simulator.Initialize()

    def step(self, torque_nm: np.ndarray, dt_s: float,
             pulse_widths_us: np.ndarray | None = None) -> LegsState:
        """Advance the simulated subject by dt_s under the exo torque and the pulse widths the
        stimulator is delivering (µs per channel; None: no stimulation)."""
        self._torque_port.FixValue(self._station_context, np.asarray(torque_nm, dtype=float))
        if pulse_widths_us is not None:
            self._pw_port.FixValue(self._station_context, pulse_widths_us)
        self._simulator.AdvanceTo(self._context.get_time() + dt_s)
        c = self._station_context
        phase = self._human.Eval(c)[HUMAN_STATE.phase][0]
        stance = [phase % 1.0 < self._stance, (phase + 0.5) % 1.0 < self._stance]
        return LegsState(self._q.Eval(c).copy(), self._v.Eval(c).copy(),
                         self._applied.Eval(c).copy(),
                         (stance[0], stance[0], stance[1], stance[1]))


WARM_UP_STEPS = 50


def _legs_worker(connection, loaded: LoadedScenario) -> None:
    """The legs process: build the simulated subject, then answer step requests until None
    (or until the session's end of the pipe closes). Stop signals are the session's to handle:
    a terminal's Ctrl-C reaches the whole process group, and the session ends this process
    through the pipe after its own shutdown."""
    for stop in STOP_SIGNALS:
        signal.signal(stop, signal.SIG_IGN)
    legs = SimulatedLegs(loaded)
    start = legs.step(np.zeros(4), 1e-3)
    # Pay every first-time cost (kernel caches, solver set-up) before the session starts, on a
    # copy: the body the session sees starts where the patient intends to be.
    warm = SimulatedLegs(loaded)
    for _ in range(WARM_UP_STEPS):
        warm.step(np.zeros(4), 0.01)
    connection.send(start)  # ready, with the starting state
    with contextlib.suppress(EOFError, OSError):  # the session is gone: end quietly
        while (request := connection.recv()) is not None:
            torque, widths, dt = request
            connection.send(legs.step(torque, dt, widths))


class LegsProcess:
    """`SimulatedLegs` in a process of its own, pipelined: `step` returns the latest state
    the process has reported and hands it the next step (the time of any period it missed is
    added to the next one, so the simulated body keeps the wall clock's pace). The emulator's
    status therefore comes every 10 ms whatever the plant costs, one period behind the
    torque, like a sensor's latency."""

    START_TIMEOUT_S = 120.0  # importing Drake and building the station in a new process

    def __init__(self, loaded: LoadedScenario, pulses: DeliveredPulses | None):
        context = multiprocessing.get_context("spawn")
        self._connection, child = context.Pipe()
        self._process = context.Process(target=_legs_worker, args=(child, loaded),
                                        name="hapc-simulated-legs", daemon=True)
        self._process.start()
        child.close()
        if not self._connection.poll(self.START_TIMEOUT_S):
            self.close()
            raise RuntimeError("the simulated legs' process did not start")
        self._latest: LegsState = self._connection.recv()
        self._pulses, self._k = pulses, len(loaded.scenario.channels)
        self._busy, self._owed = False, 0.0

    def step(self, torque_nm: np.ndarray, dt_s: float) -> LegsState:
        """The latest state; the next step is handed over if the process is free."""
        if self._busy and self._connection.poll():
            self._latest, self._busy = self._connection.recv(), False
        self._owed += dt_s
        if not self._busy:
            widths = self._pulses.widths_us() if self._pulses is not None else np.zeros(self._k)
            self._connection.send((np.asarray(torque_nm, dtype=float), widths, self._owed))
            self._busy, self._owed = True, 0.0
        return self._latest

    def close(self) -> None:
        """Stop the process (it ends with the session in any case: a daemon)."""
        with contextlib.suppress(OSError, ValueError):  # the process may be gone already
            self._connection.send(None)
        self._process.join(timeout=2.0)
        if self._process.is_alive():
            self._process.terminate()
        self._connection.close()
