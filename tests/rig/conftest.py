"""The rig's tests: all of them are marked `timing` (the rig's loop and the device emulators
keep time), and the rig station on emulated devices, stepped by hand, as a fixture."""

import dataclasses
import time
from pathlib import Path

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from hapc_drake.rig.drivers.timing import STEP_END_S
from hapc_drake.rig.station import make_rig_station, open_devices

HERE = Path(__file__).resolve().parent
PERIOD = 0.01


def pytest_collection_modifyitems(config, items):
    """Mark the tests in this folder `timing`: the README's command runs them on their own,
    after the others have run two at a time (a test beside them would make their ticks late).
    (Tests elsewhere that hold real time are marked one by one where they are.)"""
    for item in items:
        if Path(item.path).resolve().is_relative_to(HERE):
            item.add_marker(pytest.mark.timing)


class EmulatedRig:
    """The rig station on emulated devices, stepped as the runner steps it."""

    def __init__(self, loaded, ramp_s: float = 0.0):
        rig = dataclasses.replace(loaded.scenario.rig, stimulator=dataclasses.replace(
            loaded.scenario.rig.stimulator, ramp_s=ramp_s))
        self.loaded = dataclasses.replace(loaded, scenario=dataclasses.replace(
            loaded.scenario, rig=rig))
        self.devices = open_devices(self.loaded)
        self.station = make_rig_station(self.loaded, self.devices)
        self.simulator = Simulator(self.station)
        self.context = self.simulator.get_mutable_context()
        self.exo_emulator = self.devices.emulated["exo"]
        self.stim_emulator = self.devices.emulated["stimulator"]
        self.k = len(self.loaded.scenario.channels)
        self.command(np.zeros(4), np.zeros(self.k))
        self.simulator.Initialize()
        self.n = 0

    def command(self, torque, widths) -> None:
        self.station.GetInputPort("exo.torque").FixValue(self.context, np.asarray(torque, float))
        self.station.GetInputPort("fes.pulse_width").FixValue(self.context,
                                                              np.asarray(widths, float))

    def ticks(self, count: int) -> None:
        for _ in range(count):
            self.simulator.AdvanceTo(self.n * PERIOD + STEP_END_S)
            self.n += 1
            time.sleep(PERIOD)

    def output(self, name):
        return self.station.GetOutputPort(name).Eval(self.context)

    def close(self) -> None:
        for _, step in self.devices.shutdown_steps():
            step()


@pytest.fixture
def make_rig():
    """EmulatedRig(loaded, ramp_s=0.0): opens the devices of `loaded` (emulated) and steps the
    rig station by hand; whoever makes one closes it."""
    return EmulatedRig
