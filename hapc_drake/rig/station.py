"""The rig station: the RehaMove3 and Exo-H3 drivers behind exactly the port contract of the
simulated station (hapc_drake.ports), plus their devices — real, or emulated with the
scenario's simulated subject as the exoskeleton's legs (hardware in the loop)."""

from __future__ import annotations

import contextlib
import math
import os
import time
from dataclasses import dataclass, field

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import Diagram, DiagramBuilder, LeafSystem

from hapc_drake import ceilings
from hapc_drake.body.exo_h3 import H3_TORQUE_LIMIT_NM
from hapc_drake.config.scenario import LoadedScenario
from hapc_drake.ports import StationFault
from hapc_drake.rig.devices.exo_h3 import ExoH3Link
from hapc_drake.rig.devices.rehamove3 import RehaMove3
from hapc_drake.rig.drivers.exo_h3 import ExoH3
from hapc_drake.rig.drivers.rehamove3 import RehaMove3Stimulator
from hapc_drake.rig.realtime import EMULATED_DEVICE_PRIORITY
from hapc_drake.rig.safety import RM3_LL_MAX_POINT_US, ramp_factor
from hapc_drake.rig.supervisor import RigSupervisor
from hapc_drake.rig.transports.byte_stream import SerialStream
from hapc_drake.rig.transports.can_bus import open_bus

STOP_ACK_TIMEOUT_S = 0.3  # how long the shutdown waits for Ll_stop's acknowledgement


@dataclass
class RigDevices:
    """The open device clients of one session, and the emulators standing in for devices."""

    stimulator: RehaMove3
    exo: ExoH3Link
    supervisor: RigSupervisor
    emulated: dict[str, object] = field(default_factory=dict)  # "exo"/"stimulator" → emulator
    closers: list = field(default_factory=list)

    def shutdown_steps(self) -> list[tuple[str, object]]:
        """The shutdown path, stimulation first: (name, callable) for runner.shutdown_guard."""
        return [("Ll_stop", lambda: self.stimulator.stop(STOP_ACK_TIMEOUT_S)),
                ("exo motor-stopped", self.exo.safe_stop),
                ("close devices", self.close)]

    def close(self) -> None:
        """Close transports and emulators (after the shutdown steps)."""
        for close in reversed(self.closers):
            with contextlib.suppress(Exception):
                close()
        self.closers.clear()


def device_channels(loaded: LoadedScenario) -> list[int]:
    """The RehaMove3 channel of each scenario channel."""
    mapping = loaded.scenario.rig.stimulator.channel_map
    return list(mapping) if mapping else list(range(len(loaded.scenario.channels)))


def open_devices(loaded: LoadedScenario, emulate: set[str] | None = None,
                 stimulator_port: str | None = None, can_channel: str | None = None) -> RigDevices:
    """Open (or emulate) both devices, initialise the stimulator and configure the exo.

    `emulate` ⊆ {"exo", "stimulator"} (default: the scenario's `rig.emulate`); an emulated
    exoskeleton walks the scenario's simulated subject, and receives the emulated stimulator's
    pulses when both are emulated."""
    rig, s = loaded.scenario.rig, loaded.scenario
    emulate = set(rig.emulate if emulate is None else emulate)
    supervisor = RigSupervisor(len(s.channels), stale_after_s=rig.exo.stale_after_s)
    closers: list = []
    emulated: dict[str, object] = {}
    try:
        port = stimulator_port or rig.stimulator.port
        pulses = None
        if "stimulator" in emulate:
            from hapc_drake.rig.emulators.rehamove3 import emulate_on_pty
            from hapc_drake.rig.hil import DeliveredPulses

            pulses = DeliveredPulses(device_channels(loaded),
                                     hold_s=1.5 / s.controller.stim_frequency_hz)
            emulator, port = emulate_on_pty(on_pulse=pulses.on_pulse, fifo_priority=(
                EMULATED_DEVICE_PRIORITY if rig.realtime else None))
            closers.append(emulator.close)
            emulated["stimulator"] = emulator
        caps = [loaded.subject.muscles[c].pw_cap_us for c in s.channels] or [1.0]
        stream = SerialStream(port)
        closers.append(stream.close)
        current_cap = min(rig.stimulator.current_cap_ma, ceilings.CURRENT_MA)
        widest = min(max(caps), RM3_LL_MAX_POINT_US, ceilings.widest_pulse_us(current_cap))
        stimulator = RehaMove3(stream, max_width_us=widest, max_current_ma=current_cap,
                               gap_us=rig.stimulator.gap_us)
        stimulator.initialise()
        interface, channel = rig.exo.interface, can_channel or rig.exo.channel
        if "exo" in emulate:
            from hapc_drake.rig.emulators.exo_h3 import ExoH3Emulator
            from hapc_drake.rig.hil import LegsProcess

            interface, channel = "virtual", f"hapc-emulated-exo-{os.getpid()}-{time.time_ns()}"
            legs = LegsProcess(loaded, pulses)
            closers.append(legs.close)
            exo_emulator = ExoH3Emulator(channel, legs=legs, fifo_priority=(
                EMULATED_DEVICE_PRIORITY if rig.realtime else None))
            closers.append(exo_emulator.close)
            emulated["exo"] = exo_emulator
        bus = open_bus(interface, channel)
        closers.append(bus.shutdown)
        link = ExoH3Link(bus)
        link.configure()
    except BaseException:
        for close in reversed(closers):
            with contextlib.suppress(Exception):
                close()
        raise
    supervisor.add_safe_action("no further pulses, Ll_stop sent",
                               lambda: stimulator.stop(timeout_s=0.0))
    supervisor.add_safe_action("exo motor-stopped", link.safe_stop)
    return RigDevices(stimulator, link, supervisor, emulated, closers)


class SupervisorFault(LeafSystem):
    """Publishes the supervisor's fault on the abstract output `station.fault` (and keeps the
    station's devices, see `rig_devices`)."""

    def __init__(self, devices: RigDevices):
        super().__init__()
        self.devices = devices
        self._supervisor = devices.supervisor
        self.DeclareAbstractOutputPort(
            "station.fault", lambda: AbstractValue.Make(StationFault()), self._calc,
            {self.time_ticket()})

    def _calc(self, context, output) -> None:
        output.set_value(self._supervisor.fault)


def make_rig_station(loaded: LoadedScenario, devices: RigDevices) -> Diagram:
    """The rig station on open devices: the port contract, plus rig.* extras (the torque
    set-points sent, the foot switches)."""
    s, rig = loaded.scenario, loaded.scenario.rig
    period = 1.0 / s.controller.rate_hz
    ramp_s = rig.stimulator.ramp_s

    def ramp(t: float) -> float:
        return ramp_factor(t, ramp_s)

    builder = DiagramBuilder()
    exo = builder.AddNamedSystem("exo_h3", ExoH3(
        devices.exo, devices.supervisor, period_s=period,
        torque_limit_nm=min(s.controller.exo_torque_limit_nm, H3_TORQUE_LIMIT_NM),
        margin_rad=math.radians(rig.exo.range_margin_deg), ramp=ramp))
    caps = np.array([loaded.subject.muscles[c].pw_cap_us for c in s.channels])
    stim = builder.AddNamedSystem("rehamove3", RehaMove3Stimulator(
        devices.stimulator, devices.supervisor, period_s=period,
        frequency_hz=s.controller.stim_frequency_hz, device_channel=device_channels(loaded),
        cap_us=caps, current_ma=rig.stimulator.current_ma,
        current_cap_ma=rig.stimulator.current_cap_ma, ramp=ramp, data_age=exo.age_s))
    fault = builder.AddNamedSystem("fault", SupervisorFault(devices))
    builder.ExportInput(exo.GetInputPort("exo.torque"), "exo.torque")
    builder.ExportInput(stim.GetInputPort("fes.pulse_width"), "fes.pulse_width")
    for name in ("joint.position", "joint.velocity", "exo.torque_measured"):
        builder.ExportOutput(exo.GetOutputPort(name), name)
    builder.ExportOutput(stim.GetOutputPort("fes.delivered"), "fes.delivered")
    builder.ExportOutput(fault.get_output_port(), "station.fault")
    builder.ExportOutput(exo.GetOutputPort("exo.torque_sent"), "rig.exo_torque_sent")
    builder.ExportOutput(exo.GetOutputPort("exo.foot_switches"), "rig.foot_switches")
    return builder.Build()


def rig_devices(station: Diagram) -> RigDevices:
    """The devices of a rig station (to shut them down: `shutdown_steps`, then `close`)."""
    return station.GetSubsystemByName("fault").devices
