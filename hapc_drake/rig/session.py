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
from pathlib import Path

import numpy as np
from pydrake.systems.analysis import InitializeParams, Simulator
from pydrake.systems.framework import DiagramBuilder

from hapc_drake.agents.gait_fsm import GAIT
from hapc_drake.agents.path_tracker import TRACKING
from hapc_drake.config.scenario import LoadedScenario
from hapc_drake.controller import connect_station, make_controller
from hapc_drake.ports import N_JOINTS
from hapc_drake.results.tables import write_inputs
from hapc_drake.rig.drivers.timing import STEP_END_S
from hapc_drake.rig.injection import INJECTABLE, Injection
from hapc_drake.rig.lateness import LatenessPolicy, budgets_for
from hapc_drake.rig.realtime import claim_realtime
from hapc_drake.rig.recording import (
    CONTROLLER_SIGNALS,
    STATION_SIGNALS,
    SessionRecorder,
    write_session_report,
)
from hapc_drake.rig.runner import (
    LATE_AFTER_S,
    RunStats,
    TickStart,
    TickTiming,
    run_realtime,
    shutdown_guard,
    stop_on_signals,
)
from hapc_drake.rig.safety import LATE_TICK
from hapc_drake.rig.station import RigDevices, make_rig_station, open_devices
from hapc_drake.rig.tick_probe import UNKNOWN, TickProbe

STATUS_EVERY_S = 0.5       # the status line, redrawn on a terminal
FULL_COLLECTIONS_HELD = 2**31 - 1  # gc's third threshold during the loop: no full collection
LOG_STATUS_EVERY_S = 5.0   # a plain status line when stderr is not a terminal (a log)

# Faults a user (or a test) can inject into emulated devices: name → (device, what it does).
def apply_injection(injection: Injection, devices: RigDevices, loop: HeldLoop) -> None:
    """Inject a fault into an emulated device (or hold up the loop, `stall`) now."""
    stim, exo = devices.emulated.get("stimulator"), devices.emulated.get("exo")
    kind = injection.kind
    if kind == "stall":
        loop.hold(injection.stall_ms / 1e3)
        return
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


class HeldLoop:
    """The runner's sleep, which an injected stall holds up: the next wait overshoots by it, as
    when a busy machine wakes the loop late."""

    def __init__(self) -> None:
        self._extra_s = 0.0

    def hold(self, seconds: float) -> None:
        """Hold up the loop's next wake-up by `seconds`."""
        self._extra_s += seconds

    def sleep(self, seconds: float) -> None:
        """time.sleep, plus any stall pending."""
        extra, self._extra_s = self._extra_s, 0.0
        time.sleep(seconds + extra)


class CollectorHold:
    """Keeps the garbage collector's full collections out of the loop, as a context whose exit
    puts the collector back. `hold()` takes everything built so far out of its view (a full
    collection took 35 ms with Drake, numba and matplotlib loaded, seen 18 s into a session)
    and holds off full collections: the objects made since (the emulators' history, the
    recorder's) grow, and a full pass over them took 40–55 ms about 340 s into a session
    (measured: 45 ms at 342.8 s). The young generations are still collected."""

    def __init__(self) -> None:
        self._thresholds: tuple[int, int, int] | None = None

    def hold(self) -> None:
        """Freeze what exists and hold off full collections until the exit."""
        gc.collect()
        gc.freeze()
        self._thresholds = gc.get_threshold()
        gc.set_threshold(self._thresholds[0], self._thresholds[1], FULL_COLLECTIONS_HELD)

    def __enter__(self) -> CollectorHold:
        return self

    def __exit__(self, *_) -> None:
        if self._thresholds is not None:
            gc.set_threshold(*self._thresholds)
            self._thresholds = None
        gc.unfreeze()


def assemble_rig(loaded: LoadedScenario, devices: RigDevices):
    """The rig station and the controller wired by port name, as for a simulation."""
    builder = DiagramBuilder()
    station = builder.AddNamedSystem("station", make_rig_station(loaded, devices))
    controller = builder.AddNamedSystem("controller", make_controller(loaded))
    connect_station(builder, station, controller)
    return builder.Build(), station, controller


WARM_UP_TICKS = 3  # the idle controller's ticks before the session's (or the check's) clock


def idle_controller(loaded: LoadedScenario) -> Simulator:
    """A copy of the controller alone, its joints held at the path's start, run for a few
    ticks: the compiled kernels are loaded, so the next tick pays no first-time cost. The
    session runs one before its first real tick (a late tick otherwise); `hapc rig check`
    times its ticks."""
    from hapc_drake.controller.reference_path import default_path

    controller = make_controller(loaded)
    simulator = Simulator(controller)
    start = default_path().points[0]
    context = simulator.get_mutable_context()
    controller.GetInputPort("joint.position").FixValue(context, np.concatenate([start, start]))
    controller.GetInputPort("joint.velocity").FixValue(context, np.zeros(N_JOINTS))
    simulator.AdvanceTo(WARM_UP_TICKS / loaded.scenario.controller.rate_hz)
    return simulator


def _status(t: float, signals: dict, stats: RunStats, fault) -> str:
    """The live status: session time, cycles, tracking error, late ticks, fault."""
    err = np.rad2deg(np.sqrt(np.mean(signals["tracking"][TRACKING.err] ** 2)))
    cycles = signals["gait"][GAIT.cycle]
    return (f"  t {t:6.1f} s | cycles R {int(cycles[0])} L {int(cycles[1])} | error "
            f"{err:4.1f}° | late ticks {stats.late_ticks} (skipped {stats.skipped_ticks}) | "
            f"fault {fault.code}")


def _announce(fault, tty: bool) -> None:
    """Say a latched fault on stderr the moment it latches (the status line is cut first)."""
    lead = "\r\033[K" if tty else ""
    what = "stopping" if fault.code == "operator_stop" else "FAULT"
    where = "" if fault.channel is None else f" (channel {fault.channel})"
    sys.stderr.write(f"{lead}{what} at {fault.time_s:.2f} s: {fault.code}{where}: "
                     f"{fault.message}; devices in their safe state\n")
    sys.stderr.flush()


def _health(devices: RigDevices, exo_age_s: float | None) -> dict[str, str]:
    """Each device's health in a few words, for the live view."""
    def kind(device: str) -> str:
        return "emulated, " if device in devices.emulated else ""

    safe = devices.supervisor.tripped
    age = "no status yet" if exo_age_s is None else f"status {1e3 * exo_age_s:.0f} ms ago"
    return {"Exo-H3": kind("exo") + ("motor-stopped" if safe else age),
            "RehaMove3": kind("stimulator") + ("Ll_stop sent" if safe else "pulsing")}


def run_session(loaded: LoadedScenario, out: Path, *, emulate: set[str] | None = None,
                stimulator_port: str | None = None, can_channel: str | None = None,
                duration_s: float | None = None, injections: tuple[Injection, ...] = (),
                quiet: bool = False, say: Callable[[str], None] = print,
                devices: RigDevices | None = None, animation: bool = True,
                view: bool = False) -> dict:
    """Run one session into `out` (new or empty) and return its summary (and animation.html
    unless not `animation`; the operator's live view in the browser with `view`). The session
    owns `devices` (default: opened here from the scenario and the arguments) and shuts them
    down."""
    s = loaded.scenario
    period = 1.0 / s.controller.rate_hz
    if devices is None:
        say("opening the devices" + (f" (emulated: {', '.join(sorted(emulate))})" if emulate
                                     else ""))
        devices = open_devices(loaded, emulate, stimulator_port, can_channel)
    supervisor = devices.supervisor
    tty = sys.stderr.isatty()
    supervisor.on_fault = lambda fault: _announce(fault, tty)
    policy = LatenessPolicy(budgets_for(s.rig, devices.stimulator.ack_timeout_s))
    stats = RunStats(period_s=period)
    recorder: SessionRecorder | None = None
    ended, outcome = "completed (duration reached)", "completed"
    pending = sorted(injections, key=lambda i: i.at_s)
    loop = HeldLoop()
    realtime = None
    live = None
    # On a terminal one line redrawn with \r; in a log (CI, a pipe) a plain line now and then.
    status_every = STATUS_EVERY_S if tty else LOG_STATUS_EVERY_S
    # The collector's hold is released after the shutdown (the with's last exit): the full
    # collection it lets run, over a whole session's objects (over 150 ms after 10 minutes),
    # must not delay the stimulator's Ll_stop acknowledgement.
    with CollectorHold() as collector, stop_on_signals() as stop, \
            shutdown_guard(devices.shutdown_steps()) as shutdown:
        try:
            out.mkdir(parents=True, exist_ok=True)
            write_inputs(out, loaded, "hapc rig")
            idle_controller(loaded)  # the kernels loaded before the first real tick
            diagram, station, controller = assemble_rig(loaded, devices)
            exo = station.GetSubsystemByName("exo_h3")
            simulator = Simulator(diagram)
            context = simulator.get_mutable_context()
            if view:
                from hapc_drake.rig.live_view import LiveView

                live = LiveView(loaded, devices=_health(devices, None))
                live.on_stop(stop.set)
                live.start()
                say(f"live view: {live.url}")
                sys.stdout.flush()
            # Before the first exo reading: locking the memory takes some 100 ms, the
            # collection 35 ms, and the first tick's data must be fresh.
            realtime = claim_realtime(s.rig.realtime)
            collector.hold()
            simulator.Initialize()  # waits for the exoskeleton's first status cycle
            controller_context = controller.GetMyContextFromRoot(context)
            station_context = station.GetMyContextFromRoot(context)
            ports = ([(n, controller.GetOutputPort(n), controller_context)
                      for n in CONTROLLER_SIGNALS]
                     + [(n, station.GetOutputPort(n), station_context) for n in STATION_SIGNALS])
            fault_port = station.GetOutputPort("station.fault")
            recorder = SessionRecorder(out, loaded)
            last_status = [-math.inf]
            last_run = [0]

            probe: TickProbe | None = None  # opened in the loop's thread, just before it
            shares = [UNKNOWN]  # where the time went since the tick before, for the recorder

            def admit(tick: TickStart) -> bool:
                shares[0] = probe.share()
                why = policy.admit(tick, shares[0], period)
                if why is not None:
                    supervisor.trip(LATE_TICK, why, context.get_time())
                return why is None and not supervisor.tripped

            def step(n: int, _: float) -> None:
                if n > last_run[0] + 1:
                    # Slots skipped after a stall: move the diagram's clock over them without
                    # running their events (no pulse or set-point is ever sent late).
                    context.SetTime((n - 0.5) * period)
                    simulator.Initialize(InitializeParams(suppress_initialization_events=True))
                simulator.AdvanceTo(n * period + STEP_END_S)
                last_run[0] = n

            def publish(t: float, signals: dict, fault) -> None:
                live.publish(t, signals, {
                    "late_ticks": stats.late_ticks, "ticks": stats.ticks,
                    "fault_code": fault.code, "fault_message": fault.message,
                    "devices": _health(devices, exo.age_s())})

            def operator_stop(t: float) -> None:
                """Latch the operator's stop (a signal, or the view's Stop) if one came."""
                if stop() and not supervisor.tripped:
                    names = ", ".join(signal.Signals(x).name for x in stop.signals) or "Stop"
                    supervisor.request_stop(f"operator stop ({names})", t)

            def tick_end(timing: TickTiming) -> None:
                t = context.get_time()
                signals = {name: port.Eval(c) for name, port, c in ports}
                operator_stop(t)
                supervisor.check(t, exo.age_s(), signals)
                fault = fault_port.Eval(station_context)
                recorder.append(t, signals, timing, fault, exo.last_sent_age_s, shares[0],
                                policy.cause)
                if live is not None:
                    publish(t, signals, fault)
                while pending and pending[0].at_s <= t:
                    apply_injection(pending.pop(0), devices, loop)
                if not quiet and time.monotonic() - last_status[0] >= status_every:
                    last_status[0] = time.monotonic()
                    status = _status(t, signals, stats, fault)
                    sys.stderr.write(f"\r{status}   " if tty else f"{status}\n")
                    sys.stderr.flush()

            probe = TickProbe()
            try:
                run_realtime(step, period, duration_s or s.duration_s,
                             should_stop=lambda: supervisor.tripped or stop(),
                             on_tick_end=tick_end, sleep=loop.sleep, stats=stats, admit=admit)
            finally:
                probe.close()
            operator_stop(context.get_time())  # a stop that came between ticks
            if supervisor.tripped:
                fault = supervisor.watchdog.fault
                outcome = "operator_stop" if fault.code == "operator_stop" else "fault"
                if live is not None:  # the fault on the page, also when no tick ran after it
                    publish(context.get_time(), {n: p.Eval(c) for n, p, c in ports}, fault)
                ended = f"safe state after {fault.code}: {fault.message}"
        except BaseException as err:
            ended, outcome = f"error: {type(err).__name__}: {err}", "fault"
            raise
        finally:
            if realtime is not None:
                realtime.release()
            if not quiet and tty:
                sys.stderr.write("\n")  # ends the redrawn line
            if recorder is not None:
                recorder.close()
    if live is not None:
        steps = ", ".join(f"{r.name} " + ("done" if r.error is None else "FAILED")
                          + f" ({1e3 * r.duration_s:.0f} ms)" for r in shutdown.records)
        live.finish(f"session ended: {ended}; shutdown: {steps}")
    rig = {"ended": ended, "outcome": outcome, "emulated": sorted(devices.emulated),
           "t0_monotonic_s": stats.due_s[0] if stats.ticks else None,  # session time 0
           "timing": _timing(stats),
           "lateness": policy.report(supervisor.worst_data_age_s),
           "realtime": realtime.report() if realtime is not None else None,
           "faults": supervisor.report(),
           "shutdown": [{"step": r.name, "started_after_ms": round(1e3 * r.started_after_s, 3),
                         "duration_ms": round(1e3 * r.duration_s, 3),
                         "error": None if r.error is None else str(r.error)}
                        for r in shutdown.records]}
    if stop.set_at_s is not None:
        stops = [r for r in supervisor.records if r.code == "operator_stop"]
        if stops:
            rig["stop_signal_to_safe_state_ms"] = round(
                1e3 * (stops[0].detected_at_s + stops[0].to_safe_state_s - stop.set_at_s), 3)
    say("writing results… (Ctrl-C waits until the folder is whole)")
    sys.stdout.flush()
    try:
        with stop_on_signals():  # a Ctrl-C now must not lose the figures
            return write_session_report(out, loaded, rig, animation)
    finally:
        if live is not None:
            live.close()


def _timing(stats: RunStats) -> dict:
    """The runner's figures in ms (and counts), JSON-ready."""
    def ms(seconds: float) -> float | None:
        return None if not math.isfinite(seconds) else round(1e3 * seconds, 4)

    return {"rate_hz": round(1.0 / stats.period_s, 6), "ticks": stats.ticks,
            "late_after_ms": 1e3 * LATE_AFTER_S, "late_ticks": stats.late_ticks,
            "skipped_ticks": stats.skipped_ticks,
            "late_p99_ms": ms(stats.late_p99_s), "late_max_ms": ms(stats.late_max_s),
            "latency_p50_ms": ms(stats.latency_p50_s), "latency_p99_ms": ms(stats.latency_p99_s),
            "latency_max_ms": ms(stats.latency_max_s), "jitter_std_ms": ms(stats.jitter_std_s)}
