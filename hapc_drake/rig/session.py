"""A rig session: the controller Diagram of `make_controller` on the rig station, stepped tick
by tick against the wall clock, with the watchdog, the recording, the live status, injected
faults (emulated devices only) and the shutdown path that runs however the session ends."""

from __future__ import annotations

import gc
import math
import signal
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from hapc_drake.agents.gait_fsm import GAIT
from hapc_drake.agents.path_tracker import TRACKING
from hapc_drake.config.scenario import LoadedScenario
from hapc_drake.controller import connect_station, make_controller
from hapc_drake.ports import N_JOINTS
from hapc_drake.results.tables import write_inputs
from hapc_drake.rig.drivers.timing import ACT_DELAY_S
from hapc_drake.rig.recording import (
    CONTROLLER_SIGNALS,
    STATION_SIGNALS,
    SessionRecorder,
    write_session_report,
)
from hapc_drake.rig.runner import (
    RunStats,
    TickTiming,
    run_realtime,
    shutdown_guard,
    stop_on_signals,
)
from hapc_drake.rig.station import RigDevices, make_rig_station, open_devices

STATUS_EVERY_S = 0.5       # the status line, redrawn on a terminal
LOG_STATUS_EVERY_S = 5.0   # a plain status line when stderr is not a terminal (a log)

# Faults a user (or a test) can inject into emulated devices: name → (device, what it does).
INJECTABLE = {
    "electrode": ("stimulator", "electrode error on a channel (electrode:N, default 0)"),
    "stimulator-silence": ("stimulator", "the stimulator stops answering"),
    "stimulator-garbage": ("stimulator", "the stimulator's answers get corrupted"),
    "exo-silence": ("exo", "the exoskeleton stops sending status"),
    "exo-late": ("exo", "the last frame of each status cycle comes 40 ms late"),
    "exo-corrupt": ("exo", "a malformed status frame"),
    "slow-tick": (None, "one tick takes 25 ms (a missed deadline)"),
}


@dataclass(frozen=True)
class Injection:
    """One fault to inject at a session time (s)."""

    kind: str
    at_s: float
    channel: int = 0

    @classmethod
    def parse(cls, text: str) -> Injection:
        """`KIND@SECONDS` or `electrode:CHANNEL@SECONDS`; ValueError naming what is allowed."""
        what, sep, when = text.partition("@")
        kind, _, channel = what.partition(":")
        allowed = ", ".join(f"{k}@S" for k in INJECTABLE)
        try:
            at = float(when)
        except ValueError:
            at = math.nan
        if not sep or kind not in INJECTABLE or not math.isfinite(at) or at < 0 or (
                channel and (kind != "electrode" or not channel.isdigit())):
            raise ValueError(f"--inject {text}: must be KIND@SECONDS with KIND one of "
                             f"{allowed} (electrode:N@S for channel N) and SECONDS >= 0")
        return cls(kind, at, int(channel) if channel else 0)


def apply_injection(injection: Injection, devices: RigDevices) -> Callable[[], None] | None:
    """Inject a fault into an emulated device now; returns a step hook for `slow-tick`."""
    stim, exo = devices.emulated.get("stimulator"), devices.emulated.get("exo")
    kind = injection.kind
    if kind == "slow-tick":
        return lambda: time.sleep(0.025)
    device = INJECTABLE[kind][0]
    if devices.emulated.get(device) is None:
        raise ValueError(f"--inject {kind}: needs an emulated {device} (--emulate {device})")
    actions = {
        "electrode": lambda: stim.set_electrode_error(injection.channel),
        "stimulator-silence": stim.silence if stim else None,
        "stimulator-garbage": lambda: stim.corrupt_answers(True),
        "exo-silence": exo.silence if exo else None,
        "exo-late": lambda: exo.delay_last_frame(0.040),
        "exo-corrupt": lambda: exo.corrupt_next_frames(1),
    }
    actions[kind]()
    return None


def assemble_rig(loaded: LoadedScenario, devices: RigDevices):
    """The rig station and the controller wired by port name, as for a simulation."""
    builder = DiagramBuilder()
    station = builder.AddNamedSystem("station", make_rig_station(loaded, devices))
    controller = builder.AddNamedSystem("controller", make_controller(loaded))
    connect_station(builder, station, controller)
    return builder.Build(), station, controller


def warm_up(loaded: LoadedScenario) -> None:
    """Run a throwaway copy of the controller for a few ticks, so that the first real tick
    does not pay for loading the compiled kernels (a missed deadline otherwise)."""
    from hapc_drake.controller.reference_path import default_path

    controller = make_controller(loaded)
    simulator = Simulator(controller)
    start = default_path().points[0]
    context = simulator.get_mutable_context()
    controller.GetInputPort("joint.position").FixValue(context, np.concatenate([start, start]))
    controller.GetInputPort("joint.velocity").FixValue(context, np.zeros(N_JOINTS))
    simulator.AdvanceTo(3.0 / loaded.scenario.controller.rate_hz)


def _status(t: float, signals: dict, stats: RunStats, fault) -> str:
    """The live status: session time, cycles, tracking error, missed deadlines, fault."""
    err = np.rad2deg(np.sqrt(np.mean(signals["tracking"][TRACKING.err] ** 2)))
    cycles = signals["gait"][GAIT.cycle]
    return (f"  t {t:6.1f} s | cycles R {int(cycles[0])} L {int(cycles[1])} | error "
            f"{err:4.1f}° | missed deadlines {stats.missed_deadlines} | fault {fault.code}")


def run_session(loaded: LoadedScenario, out: Path, *, emulate: set[str] | None = None,
                stimulator_port: str | None = None, can_channel: str | None = None,
                duration_s: float | None = None, injections: tuple[Injection, ...] = (),
                quiet: bool = False, say: Callable[[str], None] = print,
                devices: RigDevices | None = None, animation: bool = True) -> dict:
    """Run one session into `out` (new or empty) and return its summary (and animation.html
    unless not `animation`). The session owns `devices` (default: opened here from the
    scenario and the arguments) and shuts them down."""
    s = loaded.scenario
    period = 1.0 / s.controller.rate_hz
    if devices is None:
        say("opening the devices" + (f" (emulated: {', '.join(sorted(emulate))})" if emulate
                                     else ""))
        devices = open_devices(loaded, emulate, stimulator_port, can_channel)
    supervisor = devices.supervisor
    stats = RunStats(period_s=period)
    recorder: SessionRecorder | None = None
    ended, hooks = "duration reached", []
    pending = sorted(injections, key=lambda i: i.at_s)
    # On a terminal one line redrawn with \r; in a log (CI, a pipe) a plain line now and then.
    tty = sys.stderr.isatty()
    status_every = STATUS_EVERY_S if tty else LOG_STATUS_EVERY_S
    with stop_on_signals() as stop, shutdown_guard(devices.shutdown_steps()) as shutdown:
        try:
            out.mkdir(parents=True, exist_ok=True)
            write_inputs(out, loaded, "hapc rig")
            warm_up(loaded)
            diagram, station, controller = assemble_rig(loaded, devices)
            exo = station.GetSubsystemByName("exo_h3")
            simulator = Simulator(diagram)
            context = simulator.get_mutable_context()
            # Everything built so far lives for the session: take it out of the collector's
            # view, so a full collection (35 ms with Drake, numba and matplotlib loaded, seen
            # at 18 s into a session) cannot stall a tick. Before the first exo reading: the
            # collection itself takes that long.
            gc.collect()
            gc.freeze()
            simulator.Initialize()  # waits for the exoskeleton's first status cycle
            controller_context = controller.GetMyContextFromRoot(context)
            station_context = station.GetMyContextFromRoot(context)
            ports = ([(n, controller.GetOutputPort(n), controller_context)
                      for n in CONTROLLER_SIGNALS]
                     + [(n, station.GetOutputPort(n), station_context) for n in STATION_SIGNALS])
            fault_port = station.GetOutputPort("station.fault")
            recorder = SessionRecorder(out, loaded)
            last_status = [-math.inf]

            def step(n: int, _: float) -> None:
                simulator.AdvanceTo(n * period + ACT_DELAY_S)
                for hook in hooks:
                    hook()
                hooks.clear()

            def tick_end(timing: TickTiming) -> None:
                t = context.get_time()
                signals = {name: port.Eval(c) for name, port, c in ports}
                if stop() and not supervisor.tripped:
                    names = ", ".join(signal.Signals(x).name for x in stop.signals) or "stop"
                    supervisor.request_stop(f"operator stop ({names})", t)
                supervisor.check(t, exo.age_s(), timing.missed, signals)
                fault = fault_port.Eval(station_context)
                recorder.append(t, signals, timing, fault)
                while pending and pending[0].at_s <= t:
                    hook = apply_injection(pending.pop(0), devices)
                    if hook is not None:
                        hooks.append(hook)
                if not quiet and time.monotonic() - last_status[0] >= status_every:
                    last_status[0] = time.monotonic()
                    status = _status(t, signals, stats, fault)
                    sys.stderr.write(f"\r{status}   " if tty else f"{status}\n")
                    sys.stderr.flush()

            run_realtime(step, period, duration_s or s.duration_s,
                         should_stop=lambda: supervisor.tripped, on_tick_end=tick_end,
                         stats=stats)
            if supervisor.tripped:
                ended = f"safe state after {supervisor.watchdog.fault.code}"
        except BaseException as err:
            ended = f"error: {type(err).__name__}: {err}"
            raise
        finally:
            gc.unfreeze()
            if not quiet and tty:
                sys.stderr.write("\n")  # ends the redrawn line
            if recorder is not None:
                recorder.close()
    rig = {"ended": ended, "emulated": sorted(devices.emulated),
           "t0_monotonic_s": stats.due_s[0] if stats.ticks else None,  # session time 0
           "timing": _timing(stats), "faults": supervisor.report(),
           "shutdown": [{"step": r.name, "started_after_ms": round(1e3 * r.started_after_s, 3),
                         "duration_ms": round(1e3 * r.duration_s, 3),
                         "error": None if r.error is None else str(r.error)}
                        for r in shutdown.records]}
    if stop.set_at_s is not None:
        stops = [r for r in supervisor.records if r.code == "operator_stop"]
        if stops:
            rig["stop_signal_to_safe_state_ms"] = round(
                1e3 * (stops[0].detected_at_s + stops[0].to_safe_state_s - stop.set_at_s), 3)
    return write_session_report(out, loaded, rig, animation)


def _timing(stats: RunStats) -> dict:
    """The runner's figures in ms (and counts), JSON-ready."""
    def ms(seconds: float) -> float | None:
        return None if not math.isfinite(seconds) else round(1e3 * seconds, 4)

    return {"rate_hz": round(1.0 / stats.period_s, 6), "ticks": stats.ticks,
            "latency_p50_ms": ms(stats.latency_p50_s), "latency_p99_ms": ms(stats.latency_p99_s),
            "latency_max_ms": ms(stats.latency_max_s), "jitter_std_ms": ms(stats.jitter_std_s),
            "jitter_max_ms": ms(stats.jitter_max_s), "missed_deadlines": stats.missed_deadlines,
            "overruns": stats.overruns, "skipped_ticks": stats.skipped_ticks}
