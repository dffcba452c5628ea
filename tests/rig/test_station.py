"""The rig station against the emulators: the same ports as the simulated station, and each
driver's limits checked on what the emulated devices actually received (over a real pty for
the stimulator, python-can's virtual bus for the exoskeleton)."""

import math
import time

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import PortDataType

from hapc_drake.config.scenario import load_scenario
from hapc_drake.ports import STATION_INPUTS, STATION_OUTPUTS
from hapc_drake.rig.codecs.exo_h3_can import ControlType
from hapc_drake.rig.safety import ramp_factor
from hapc_drake.rig.station import rig_devices
from hapc_drake.station import make_station


@pytest.fixture(scope="module")
def loaded():
    return load_scenario("rig_emulated")


def _ports(diagram) -> tuple[dict, dict]:
    """The contract ports (namespaced sim.* / rig.* extras left out): name → size/'abstract'."""
    def size(port):
        return "abstract" if port.get_data_type() == PortDataType.kAbstractValued else port.size()

    inputs = {diagram.get_input_port(i).get_name(): size(diagram.get_input_port(i))
              for i in range(diagram.num_input_ports())}
    outputs = {diagram.get_output_port(i).get_name(): size(diagram.get_output_port(i))
               for i in range(diagram.num_output_ports())}
    contract = {n: s for n, s in outputs.items() if not n.startswith(("sim.", "rig."))}
    return inputs, contract


def test_rig_and_simulated_stations_have_identical_ports(loaded):
    station = make_station(loaded, hardware=True)  # the scenario emulates both devices
    try:
        k = len(loaded.scenario.channels)
        expected_in = {n: k if s == "k" else s for n, s in STATION_INPUTS.items()}
        expected_out = {n: k if s == "k" else s for n, s in STATION_OUTPUTS.items()}
        assert _ports(station) == _ports(make_station(loaded)) == (expected_in, expected_out)
        fault = station.GetOutputPort("station.fault").Eval(station.CreateDefaultContext())
        assert fault.code == "none"
    finally:
        devices = rig_devices(station)
        for _, step in devices.shutdown_steps():
            step()


@pytest.fixture
def rig(loaded, make_rig):
    r = make_rig(loaded)
    yield r
    r.close()


def test_stimulator_sends_biphasic_charge_balanced_pulses_at_25_hz(rig):
    caps = [rig.loaded.subject.muscles[c].pw_cap_us for c in rig.loaded.scenario.channels]
    rig.command(np.zeros(4), [300.0, 0.0, 450.0, 5000.0])  # the last one above its cap
    rig.ticks(100)  # 1 s
    pulses = rig.stim_emulator.pulses()
    by_channel = {c: [p for p in pulses if p.channel == c] for c in range(4)}
    assert not by_channel[1]  # 0 µs: no pulse
    for channel, width in ((0, 300), (2, 450), (3, min(5000, caps[3]))):
        mine = by_channel[channel]
        assert 23 <= len(mine) <= 26  # 25 Hz for one second
        for p in mine:
            (w1, i1), (gap, i0), (w2, i2) = ((q.duration_us, q.current_ma) for q in p.points)
            assert (w1, w2, gap) == (width, width, 100)
            assert (i1, i0, i2) == (25.0, 0.0, -25.0)  # charge-balanced: +I·w − I·w = 0
    delivered = rig.output("fes.delivered")
    np.testing.assert_array_equal(delivered, [300.0, 0.0, 450.0, min(5000, caps[3])])


@settings(max_examples=12, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.lists(st.one_of(st.floats(allow_nan=False, allow_infinity=False, width=32),
                          st.sampled_from([1e9, -1e9, 16000.0, 4096.0, 801.0, 1e-300])),
                min_size=4, max_size=4))
def test_no_pulse_ever_exceeds_the_caps_whatever_the_controller_asks(rig, widths):
    caps = np.array([rig.loaded.subject.muscles[c].pw_cap_us
                     for c in rig.loaded.scenario.channels])
    cap_ma = rig.loaded.scenario.rig.stimulator.current_cap_ma
    rig.command(np.zeros(4), widths)
    rig.ticks(5)
    for p in rig.stim_emulator.pulses():
        assert 0 < p.width_us <= caps[p.channel]
        assert all(abs(q.current_ma) <= cap_ma for q in p.points)
    assert not rig.devices.supervisor.tripped


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_a_non_finite_pulse_width_stops_stimulation_and_the_exo(rig, bad):
    rig.command(np.zeros(4), [200.0, 200.0, 200.0, 200.0])
    rig.ticks(10)
    rig.command(np.zeros(4), [200.0, bad, 200.0, 200.0])
    rig.ticks(6)
    assert rig.devices.supervisor.fault.code == "non_finite"
    stopped_at = time.monotonic()
    rig.ticks(10)
    assert not [p for p in rig.stim_emulator.pulses() if p.time_s > stopped_at]
    assert not rig.stim_emulator.initialised  # Ll_stop arrived: high voltage off
    assert set(rig.exo_emulator.control_types) == {ControlType.MOTOR_STOPPED}


def test_stimulation_ramps_in(loaded, make_rig):
    rig = make_rig(loaded, ramp_s=1.0)
    try:
        rig.command(np.zeros(4), [400.0] * 4)
        rig.ticks(150)
        first = min(p.time_s for p in rig.stim_emulator.pulses()) - 0.001
        widths = [(p.time_s, p.width_us) for p in rig.stim_emulator.pulses() if p.channel == 0]
        assert widths[0][1] < 100  # the first pulse is well below the command
        assert all(b[1] >= a[1] for a, b in zip(widths, widths[1:], strict=False))  # monotone
        assert widths[-1][1] == 400
        for t, w in widths:  # never above the ramp (the ramp runs on diagram time ≈ wall time)
            assert w <= 400 * ramp_factor(t - first + 0.05, 1.0) + 1
    finally:
        rig.close()


def test_exo_torque_is_clamped_and_set_points_are_whole_newton_metres(rig):
    rig.command([1e6, 73.0, 12.4, -0.6], np.zeros(rig.k))  # away from the range stops
    rig.ticks(5)
    sent = rig.output("rig.exo_torque_sent")
    np.testing.assert_array_equal(sent, [50.0, 50.0, 12.0, -1.0])
    assert list(rig.exo_emulator.torque_setpoint_nm)[:2] == [50, 50]  # bus order: hip, knee
    assert not rig.devices.supervisor.tripped


def test_no_torque_pushes_a_joint_out_of_its_h3_range(rig):
    rig.ticks(3)
    q = rig.output("joint.position")
    limit_margin = math.radians(rig.loaded.scenario.rig.exo.range_margin_deg)
    # drive the right knee into its extension stop (−5°) with the largest torque allowed
    rig.command([0.0, -50.0, 0.0, 0.0], np.zeros(rig.k))
    for _ in range(200):
        rig.ticks(1)
        q = rig.output("joint.position")
        if rig.output("rig.exo_torque_sent")[1] == 0.0:
            break
    assert q[1] <= math.radians(-5.0) + limit_margin + math.radians(1.0)
    assert rig.output("rig.exo_torque_sent")[1] == 0.0  # outwards: blocked near the stop
    rig.command([0.0, 20.0, 0.0, 0.0], np.zeros(rig.k))
    rig.ticks(2)
    assert rig.output("rig.exo_torque_sent")[1] == 20.0  # inwards passes


def test_non_finite_torque_command_motor_stops_the_exo(rig):
    rig.command([0.0, math.nan, 0.0, 0.0], np.zeros(rig.k))
    rig.ticks(3)
    assert rig.devices.supervisor.fault.code == "non_finite"
    assert set(rig.exo_emulator.control_types) == {ControlType.MOTOR_STOPPED}
    fault = rig.station.GetOutputPort("station.fault").Eval(rig.context)
    assert fault.code == "non_finite" and "exo.torque" in fault.message
    assert isinstance(AbstractValue.Make(fault).get_value(), type(fault))


def test_the_driver_holds_the_stimulation_ceilings_whatever_the_files_said(loaded, make_rig):
    """The last line of defence: 1000 µs caps with 60 mA pulses, which the rig block's check
    refuses (60 µC per phase) but which reach the driver here (devices opened in code, no file
    check ran), still give at most the charge ceiling's width (40 µC / 60 mA = 667 µs)."""
    import dataclasses

    from hapc_drake import ceilings

    muscles = {c: dataclasses.replace(m, pw_cap_us=1000.0)
               for c, m in loaded.subject.muscles.items()}
    stim = dataclasses.replace(loaded.scenario.rig.stimulator, current_ma=60.0,
                               current_cap_ma=60.0)
    reckless = dataclasses.replace(
        loaded, subject=dataclasses.replace(loaded.subject, muscles=muscles),
        scenario=dataclasses.replace(loaded.scenario, rig=dataclasses.replace(
            loaded.scenario.rig, stimulator=stim)))
    rig = make_rig(reckless)
    try:
        rig.command(np.zeros(4), [5000.0, 16000.0, 900.0, 600.0])
        rig.ticks(20)
        widest = ceilings.widest_pulse_us(60.0)
        pulses = rig.stim_emulator.pulses()
        assert {p.channel for p in pulses} == {0, 1, 2, 3}
        assert max(p.width_us for p in pulses) == int(widest)  # 666 µs: clamped, not refused
        assert all(p.width_us <= widest for p in pulses)
        assert min(p.width_us for p in pulses if p.channel == 3) == 600  # below it: as asked
    finally:
        rig.close()
