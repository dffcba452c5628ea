"""The lateness policy against hand-derived cases, and the drivers' refusal to send a command
computed from data older than the budget (on emulated devices)."""

import math
import os
import time

import numpy as np
import pytest

from hapc_drake.config.scenario import load_scenario
from hapc_drake.rig.codecs.exo_h3_can import ControlType
from hapc_drake.rig.drivers.timing import ACT_DELAY_S, STEP_END_S
from hapc_drake.rig.lateness import LATE_CAUSES, Budgets, LatenessPolicy, late_cause
from hapc_drake.rig.runner import TickStart
from hapc_drake.rig.safety import STALE_EXO
from hapc_drake.rig.supervisor import RigSupervisor
from hapc_drake.rig.tick_probe import UNKNOWN, TickProbe, TickShare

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
    assert why == "4 late ticks within 1 s (rig.late_ticks_allowed: 3); cause: unexplained"
    spaced = LatenessPolicy(BUDGETS)
    assert all(spaced.admit(tick(0.4 * k, skipped=1)) is None for k in range(20))
    assert spaced.most_late_in_window == 3


def share_ms(own=1.5, runqueue=0.0, threads=1.0, steal=0.0, faults=0) -> TickShare:
    return TickShare(own / 1e3, runqueue / 1e3, threads / 1e3, steal / 1e3, faults)


@pytest.mark.parametrize("share, cause", [
    (share_ms(steal=20.0), "vm"),               # a 12 ms late tick: half of it is 6 ms
    (share_ms(runqueue=7.0), "machine"),
    (share_ms(threads=9.0, runqueue=7.0), "threads"),  # the biggest covering share
    (share_ms(own=13.0), "step"),
    (share_ms(own=5.9, threads=5.9), "unexplained"),  # neither covers half of 12 ms
    (UNKNOWN, "unexplained"),                   # NaN covers nothing
    (share_ms(steal=20.0, faults=1), "paging"),  # a wait for the disk, whatever else came
])
def test_a_late_tick_is_given_the_biggest_share_that_covers_half_its_lateness(share, cause):
    # Gap 22 ms at a 10 ms period: 12 ms over, though the wake-up itself was 2 ms late.
    assert late_cause(tick(1.0, gap_s=0.022, late_s=0.002, skipped=1), share, 0.010) == cause
    assert late_cause(tick(1.0, gap_s=0.011, late_s=0.001), share, 0.010) is None  # not late


def test_the_policy_counts_late_ticks_by_cause_and_names_the_cause_of_a_refusal():
    policy = LatenessPolicy(BUDGETS)
    assert policy.admit(tick(1.0, gap_s=0.020, late_s=0.010), share_ms(steal=10.0), 0.01) is None
    assert policy.admit(tick(2.0, gap_s=0.017, late_s=0.007), share_ms(runqueue=6.0),
                        0.01) is None
    why = policy.admit(tick(3.0, gap_s=0.045, late_s=0.035), share_ms(steal=30.0), 0.01)
    assert why == ("tick 45.0 ms after the one before (the Exo-H3 link allows 30 ms); cause: vm, "
                   "steal 30.0 ms, run queue 0.0 ms, other threads 1.0 ms, own CPU 1.5 ms")
    assert policy.report(0.0)["late_causes"] == {  # the refused one never ran
        "paging": 0, "vm": 1, "machine": 1, "threads": 0, "step": 0, "unexplained": 0}
    assert set(policy.causes) == set(LATE_CAUSES)


def _spin_cpu(seconds: float) -> None:
    """Busy-loop until this thread has used `seconds` of CPU (not of wall time)."""
    end = time.thread_time() + seconds
    while time.thread_time() < end:
        pass


@pytest.mark.skipif(not hasattr(os, "sched_getaffinity"), reason="Linux's counters")
def test_the_probe_tells_own_work_from_other_threads_and_from_sleep():
    import threading

    probe = TickProbe()
    try:
        _spin_cpu(0.030)
        own = probe.share()
        assert own.own_cpu_s >= 0.030 and own.threads_s < 0.010
        worker = threading.Thread(target=_spin_cpu, args=(0.030,))
        worker.start()
        worker.join()
        other = probe.share()
        assert other.threads_s >= 0.030 and other.own_cpu_s < 0.010
        time.sleep(0.030)
        slept = probe.share()
        assert slept.own_cpu_s < 0.005 and slept.threads_s < 0.005
        assert slept.runqueue_s >= 0.0 and slept.steal_s >= 0.0  # read, not NaN, on Linux
        assert slept.major_faults >= 0.0
    finally:
        probe.close()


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
def loaded_rig(make_rig):
    rig = make_rig(load_scenario("rig_emulated"))  # stepped by hand (tests/rig/conftest.py)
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
