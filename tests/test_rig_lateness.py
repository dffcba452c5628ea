"""The lateness policy against hand-derived cases, and the drivers' refusal to send a command
computed from data older than the budget (on emulated devices)."""

import math
import time

import numpy as np
import pytest

from hapc_drake.config.scenario import load_scenario
from hapc_drake.rig.codecs.exo_h3_can import ControlType
from hapc_drake.rig.drivers.timing import ACT_DELAY_S, STEP_END_S
from hapc_drake.rig.lateness import Budgets, LatenessPolicy
from hapc_drake.rig.runner import TickStart
from hapc_drake.rig.safety import STALE_EXO
from hapc_drake.rig.supervisor import RigSupervisor

TORQUE_SET_POINT_ID = 73  # protocols.md: the Exo-H3's torque set-point command
BUDGETS = Budgets(exo_link_s=0.030, stimulator_ack_s=0.200, data_age_s=0.030,
                  late_ticks_allowed=3, window_s=1.0)


def tick(start_s: float, gap_s: float = 0.010, late_s: float = 0.0, skipped: int = 0):
    return TickStart(0, start_s, start_s, late_s, gap_s, skipped)


@pytest.mark.parametrize("stall_ms, rides", [(5, True), (15, True), (19.9, True), (20.1, False),
                                             (25, False), (60, False)])
def test_a_stall_rides_through_while_the_exo_link_budget_holds(stall_ms, rides):
    # A tick held up by the stall follows the one before by a period + the stall: the Exo-H3's
    # 30 ms link rule allows stalls up to 20 ms at 100 Hz.
    policy = LatenessPolicy(BUDGETS)
    why = policy.admit(tick(1.0, gap_s=0.010 + stall_ms / 1e3, late_s=stall_ms / 1e3))
    assert (why is None) == rides
    if not rides:
        assert "Exo-H3 link allows 30 ms" in why and policy.refusal == why
    assert policy.exo_link.worst_s == pytest.approx(0.010 + stall_ms / 1e3)


def test_the_stimulator_budget_applies_when_it_is_the_tighter():
    policy = LatenessPolicy(Budgets(exo_link_s=1.0, stimulator_ack_s=0.2, data_age_s=0.03,
                                    late_ticks_allowed=100, window_s=10.0))
    assert policy.admit(tick(1.0, gap_s=0.19)) is None
    assert "RehaMove3's answers time out after 200 ms" in policy.admit(tick(2.0, gap_s=0.21))


def test_too_many_late_ticks_in_the_window_stop_the_session():
    # Allowed 3 per 1 s: late ticks at 0.0, 0.3, 0.6 pass, a 4th at 0.9 is refused; spaced
    # 0.4 s apart the window never holds more than 3 (the one 1 s back has left it).
    policy = LatenessPolicy(BUDGETS)
    late = 0.006  # more than LATE_AFTER_S
    assert [policy.admit(tick(t, late_s=late)) for t in (0.0, 0.3, 0.6)] == [None] * 3
    assert policy.admit(tick(0.65)) is None  # an on-time tick does not count
    why = policy.admit(tick(0.9, late_s=late))
    assert why == "4 late ticks within 1 s (rig.late_ticks_allowed: 3)"
    spaced = LatenessPolicy(BUDGETS)
    assert all(spaced.admit(tick(0.4 * k, skipped=1)) is None for k in range(20))
    assert spaced.most_late_in_window == 3


def test_the_report_says_how_close_each_budget_came():
    policy = LatenessPolicy(BUDGETS)
    policy.admit(tick(1.0, gap_s=0.025))
    report = policy.report(worst_data_age_s=0.012)
    assert report["exo_link"] == {"limit_ms": 30.0, "worst_ms": 25.0, "margin_ms": 5.0}
    assert report["stimulator_ack"] == {"limit_ms": 200.0, "worst_ms": 25.0, "margin_ms": 175.0}
    assert report["data_age"] == {"limit_ms": 30.0, "worst_ms": 12.0, "margin_ms": 18.0}
    assert report["refused"] is None


def test_the_supervisor_refuses_a_command_from_data_older_than_the_budget():
    supervisor = RigSupervisor(2, stale_after_s=0.030)
    assert supervisor.fresh_enough(0.029, "exo torque", 1.0)
    assert supervisor.fresh_enough(0.030, "exo torque", 1.0)  # exactly the limit passes
    assert not supervisor.tripped and supervisor.worst_data_age_s == 0.030
    assert not supervisor.fresh_enough(0.0301, "pulses", 1.5)
    fault = supervisor.fault
    assert fault.code == STALE_EXO and fault.time_s == 1.5
    assert fault.message == "pulses not sent: computed from exo data 30.1 ms old (limit 30 ms)"
    for age in (None, math.nan):
        other = RigSupervisor(2, stale_after_s=0.030)
        assert not other.fresh_enough(age, "exo torque", 0.0) and other.tripped


@pytest.fixture
def loaded_rig():
    from test_rig_station import Rig  # the rig station on emulated devices, stepped by hand

    rig = Rig(load_scenario("rig_emulated"))
    yield rig
    rig.close()


def test_no_torque_or_pulse_goes_out_from_data_held_up_past_the_budget(loaded_rig):
    """On emulated devices: sense, then a 45 ms stall before the commands of the same tick.
    The exo driver sends no set-point and the stimulator no pulse from those data (the safe
    stop's zero set-point alone goes out); the fault is stale_exo and the exoskeleton is
    motor-stopped."""
    rig = loaded_rig
    rig.command(np.full(4, 5.0), np.full(rig.k, 300.0))
    rig.ticks(30)  # settled: set-points and pulses go out
    assert rig.devices.supervisor.fault.code == "none"
    commands, pulses = len(rig.exo_emulator.commands), len(rig.stim_emulator.pulses())
    # the next tick's sensing (ACT_DELAY_S before it), then the stall, then its commands
    due = rig.n * 0.01
    rig.simulator.AdvanceTo(due - ACT_DELAY_S + 1e-6)
    time.sleep(0.045)
    rig.simulator.AdvanceTo(due + STEP_END_S)
    fault = rig.devices.supervisor.fault
    assert fault.code == STALE_EXO and "not sent" in fault.message
    set_points = [c.values for c in rig.exo_emulator.commands[commands:]
                  if c.arbitration_id == TORQUE_SET_POINT_ID]
    assert all(not any(v) for v in set_points)  # only the safe stop's zero set-point
    assert len(rig.stim_emulator.pulses()) == pulses
    deadline = time.monotonic() + 2.0  # the emulator takes the motor-stop frame off the bus
    while set(rig.exo_emulator.control_types) != {ControlType.MOTOR_STOPPED}:
        assert time.monotonic() < deadline, "the exoskeleton was not motor-stopped"
        time.sleep(0.005)


def test_each_tick_sends_its_own_set_points_within_its_step(loaded_rig):
    """A tick's step runs its sensing, the controller and its commands: after k steps k set-point
    frames are on the bus (Drake leaves an event due exactly where AdvanceTo stops to the next
    call, so a step that stopped at the commands' time would send each a tick late)."""
    rig = loaded_rig
    before = sum(c.arbitration_id == TORQUE_SET_POINT_ID for c in rig.exo_emulator.commands)
    rig.ticks(10)
    after = sum(c.arbitration_id == TORQUE_SET_POINT_ID for c in rig.exo_emulator.commands)
    assert after - before == 10
    assert rig.devices.supervisor.worst_data_age_s < 0.030
