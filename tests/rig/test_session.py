"""Whole rig sessions on the emulators (hardware in the loop on the simulated walker): the
closed loop walks and adapts like the simulation, every injected fault ends in the safe
state, an electrode error stops only its channel, and an exception still stops everything."""

import csv
import dataclasses
import gc
import json
import math
import time

import numpy as np
import pytest

from hapc_drake.config.scenario import load_scenario
from hapc_drake.results.tables import align
from hapc_drake.rig.codecs.exo_h3_can import ControlType
from hapc_drake.rig.lateness import LATE_CAUSES
from hapc_drake.rig.session import (
    FULL_COLLECTIONS_HELD,
    CollectorHold,
    Injection,
    run_session,
)
from hapc_drake.rig.station import open_devices
from hapc_drake.sim.simulate import simulate
from tests.helpers import assert_ilc_laws_hold

SECONDS = 20.0


def tolerant(loaded, stale_after_s: float = 0.5):
    """The scenario with an exo link budget (and data age) of `stale_after_s` and no limit on
    late ticks: a rare stall of this shared machine (20–250 ms, see the README) must not end a
    session whose subject is something else."""
    exo = dataclasses.replace(loaded.scenario.rig.exo, stale_after_s=stale_after_s)
    rig = dataclasses.replace(loaded.scenario.rig, late_ticks_allowed=100000, exo=exo)
    return dataclasses.replace(loaded, scenario=dataclasses.replace(loaded.scenario, rig=rig))


@pytest.fixture(scope="module")
def loaded():
    return load_scenario("rig_emulated")


def read_csv(path):
    with path.open() as f:
        return list(csv.DictReader(f))


@pytest.fixture(scope="module")
def walked(loaded, tmp_path_factory):
    """20 s of emulated walking; run again (at most three times) if one of this machine's
    stalls outlasted the stimulator's 200 ms ack timeout and stopped it (a transport error,
    the machine's, not the rig's: see the README's real-time figures)."""
    for _ in range(3):
        out = tmp_path_factory.mktemp("walk")
        summary = run_session(tolerant(loaded), out, duration_s=SECONDS, quiet=True)
        if summary["rig"]["outcome"] == "completed":
            break
    return out, summary


def test_twenty_seconds_of_emulated_walking_resemble_the_simulation(loaded, walked):
    out, summary = walked
    assert summary["rig"]["outcome"] == "completed"
    # slots lost to the machine's own stalls are skipped, not run late (this VM loses up to
    # ~6 % of a 20 s run to them at times: benchmarks/scheduling.py, README "Real-time figures")
    assert summary["rig"]["timing"]["ticks"] >= 0.85 * SECONDS * 100
    ticks = read_csv(out / "ticks.csv")
    assert len(ticks) == summary["rig"]["timing"]["ticks"]
    sim = align(simulate(loaded, duration_s=SECONDS), len(loaded.scenario.channels))
    rig_error = summary["whole_run"]["overall"]["rms_tracking_error_deg"]
    sim_error = float(np.rad2deg(np.sqrt(np.mean(sim.err ** 2))))
    assert 0.5 * sim_error < rig_error < 2.0 * sim_error
    cycles = summary["cycles_completed"]
    sim_cycles = sim.cycle[-1]
    for leg, n in zip(("right", "left"), sim_cycles, strict=True):
        assert abs(cycles[leg] - n) <= 2
    # the adaptation runs: the stiffness falls from K0 and γ below 1, as in the simulation
    rows = read_csv(out / "cycles.csv")
    last = rows[-1]
    assert float(last["K_knee_swing"]) < 340.0 and sim.stiffness[-1].min() < 340.0
    assert min(float(last[f"gamma_{g}_{p}"]) for g in ("quadriceps", "hamstrings")
               for p in ("stance", "swing")) < 1.0
    assert assert_ilc_laws_hold(rows, loaded.scenario.channels) >= 20
    # the stimulator's delivered pulses reached the simulated muscles: stimulation happened
    assert summary["whole_run"]["overall"]["rms_stimulation_us"] > 10.0
    assert max(float(r["pw_delivered_hamstrings_r"]) for r in ticks) > 0


def test_session_folder_holds_the_results_and_timing(walked):
    out, summary = walked
    for name in ("ticks.csv", "cycles.csv", "summary.json", "scenario.yaml", "subject.yaml",
                 "fig3_adaptation.png", "path.png", "joints.png", "motion.mot", "controls.sto"):
        assert (out / name).is_file(), name
    assert json.loads((out / "summary.json").read_text()) == summary
    timing = summary["rig"]["timing"]
    assert timing["latency_p50_ms"] <= timing["latency_p99_ms"] <= timing["latency_max_ms"]
    assert timing["rate_hz"] == 100.0
    row = read_csv(out / "ticks.csv")[-1]
    for column in ("tick", "latency_ms", "late_ms", "skipped_before", "data_age_ms", "fault",
                   "K_right_knee_swing",
                   "gamma_hamstrings_r_swing", "exo_torque_sent_right_knee",
                   "pw_delivered_quadriceps_l"):
        assert column in row
    assert [s["step"] for s in summary["rig"]["shutdown"]] == [
        "Ll_stop", "exo motor-stopped", "close devices"]


FAULTS = [  # injected fault (--inject's form), the fault it must end in, the longest time to
    # detect it (s)
    ("exo-silence", "stale_exo", 0.045),
    ("exo-late", "stale_exo", 0.06),
    ("exo-corrupt", "transport_error", 0.03),
    ("stimulator-silence", "transport_error", 0.30),
    ("stimulator-garbage", "transport_error", 0.10),
    ("stall:60", "late_tick", 0.08),
]


def motor_stopped(exo, within_s: float = 1.0) -> bool:
    """Every joint of the emulated exo motor-stopped (its thread may take a moment to handle
    the last command on a busy machine)."""
    deadline = time.monotonic() + within_s
    while set(exo.control_types) != {ControlType.MOTOR_STOPPED} and time.monotonic() < deadline:
        time.sleep(0.01)
    return set(exo.control_types) == {ControlType.MOTOR_STOPPED}


def _session_with_fault(loaded, out, kind, code, within_s):
    """A 3 s session with the fault injected at `at` s (returned): 1 s, or 0.3 s for the
    faults whose budget is strict (a stall, the stale exo faults: 30 ms), so that one of this
    machine's stalls before the injection is less likely.
    The watchdog is as strict as the bundled scenario in what the test is about and tolerant
    elsewhere. This shared machine stalls the whole process now and then (20–250 ms, see the
    README): a stall that trips the watchdog before the injection, or delays the detection or
    the safe actions past their bounds, is the machine's, and the session is run again (at most
    three times, five for the strict ones)."""
    strict_stale = loaded.scenario.rig.exo.stale_after_s
    strict = code in ("late_tick", "stale_exo")  # a stall alone can trip these
    at = 0.3 if strict else 1.0
    for attempt in range(5 if strict else 3):
        scenario = tolerant(loaded, strict_stale if strict else 0.5)
        devices = open_devices(scenario)
        folder = out / f"s{attempt}"
        summary = run_session(scenario, folder, duration_s=3.0, quiet=True, devices=devices,
                              injections=(Injection.parse(f"{kind}@{at}"),))
        faults = summary["rig"]["faults"]
        if faults and faults[0]["code"] == code and \
                at <= faults[0]["time_s"] <= at + within_s + 0.011 and \
                faults[0]["to_safe_state_ms"] < 10.0:  # (a stall inside the shutdown, too)
            break
    return devices, summary, folder, at


@pytest.mark.parametrize(("kind", "code", "within_s"), FAULTS)
def test_each_injected_fault_reaches_the_safe_state(loaded, tmp_path, kind, code, within_s):
    devices, summary, folder, at = _session_with_fault(loaded, tmp_path, kind, code,
                                                       within_s)
    stim, exo = devices.emulated["stimulator"], devices.emulated["exo"]
    rig = summary["rig"]
    assert rig["ended"].startswith(f"safe state after {code}: ") and rig["outcome"] == "fault"
    fault = rig["faults"][0]
    assert fault["code"] == code
    assert at <= fault["time_s"] <= at + within_s + 0.011
    assert fault["to_safe_state_ms"] < 10.0  # the safe actions were issued within the tick
    assert fault["actions"] == ["no further pulses, Ll_stop sent", "exo motor-stopped"]
    assert motor_stopped(exo)
    ticks = read_csv(folder / "ticks.csv")
    after = [r for r in ticks if float(r["time"]) > fault["time_s"] + 0.011]
    assert all(float(r[f"exo_torque_sent_{j}"]) == 0.0 for r in after
               for j in ("right_hip", "right_knee", "left_hip", "left_knee"))
    t0 = rig["t0_monotonic_s"]  # the pulses' clock at session time 0
    assert not [p for p in stim.pulses() if p.time_s - t0 > fault["time_s"] + 0.011]
    if kind != "stimulator-silence":  # a silent stimulator cannot acknowledge anything
        assert not stim.initialised  # Ll_stop reached it: high voltage off


def test_an_electrode_error_stops_that_channel_only(loaded, tmp_path):
    scenario = tolerant(loaded)
    devices = open_devices(scenario)
    stim = devices.emulated["stimulator"]
    summary = run_session(scenario, tmp_path / "s", duration_s=4.0, quiet=True,
                          devices=devices, injections=(Injection("electrode", 1.5, channel=1),))
    assert summary["rig"]["outcome"] == "completed"
    faults = summary["rig"]["faults"]
    assert [(f["code"], f["channel"]) for f in faults] == [("electrode_error", 1)]
    t0 = summary["rig"]["t0_monotonic_s"]
    later = [p for p in stim.pulses() if p.time_s - t0 > faults[0]["time_s"] + 0.011]
    assert later and not [p for p in later if p.channel == 1]
    ticks = read_csv(tmp_path / "s" / "ticks.csv")
    assert ticks[-1]["fault"] == "electrode_error" and ticks[-1]["fault_channel"] == "1"


def test_full_collections_are_held_off_through_the_loop_and_the_shutdown(loaded, tmp_path):
    # The hold by itself: frozen and no third-generation threshold inside, all back after.
    before = gc.get_threshold()
    with CollectorHold() as collector:
        collector.hold()
        assert gc.get_threshold() == (*before[:2], FULL_COLLECTIONS_HELD)
        assert gc.get_freeze_count() > 0
    assert gc.get_threshold() == before and gc.get_freeze_count() == 0
    # In a session: still held while the devices shut down (a full collection then would
    # delay Ll_stop's acknowledgement), put back once the session returns.
    devices = open_devices(tolerant(loaded))
    seen = []
    steps = devices.shutdown_steps
    devices.shutdown_steps = lambda: [("look", lambda: seen.append(gc.get_threshold()))] + steps()
    run_session(tolerant(loaded), tmp_path / "s", duration_s=0.3, quiet=True, devices=devices,
                animation=False)
    assert seen == [(*before[:2], FULL_COLLECTIONS_HELD)]
    assert gc.get_threshold() == before and gc.get_freeze_count() == 0


def test_an_exception_mid_session_still_sends_ll_stop_and_stops_the_exo(loaded, tmp_path,
                                                                       monkeypatch):
    scenario = tolerant(loaded)
    devices = open_devices(scenario)
    stim, exo = devices.emulated["stimulator"], devices.emulated["exo"]
    import hapc_drake.rig.session as session

    calls = {"n": 0}
    real = session.SessionRecorder.append

    def failing(self, *args):
        calls["n"] += 1
        if calls["n"] == 150:
            raise RuntimeError("a bug in the recording")
        return real(self, *args)

    monkeypatch.setattr(session.SessionRecorder, "append", failing)
    with pytest.raises(RuntimeError, match="a bug in the recording"):
        run_session(scenario, tmp_path / "s", duration_s=5.0, quiet=True, devices=devices)
    assert not stim.initialised  # Ll_stop arrived
    assert motor_stopped(exo)
    assert len(read_csv(tmp_path / "s" / "ticks.csv")) == 149  # flushed on the way out


def machine_stalled(row: dict) -> bool:
    """Whether the hypervisor (steal) or other processes (run queue) took more than 1 ms of
    the interval before this ticks.csv row's tick."""
    taken = [float(row[c]) for c in ("steal_ms", "runqueue_ms")]
    return sum(v for v in taken if math.isfinite(v)) > 1.0


def stalled_before(ticks: list[dict], time_s: float, ticks_before: int = 5) -> bool:
    """Whether the machine stalled (machine_stalled) in one of the ticks up to `time_s`."""
    index = max((i for i, r in enumerate(ticks) if float(r["time"]) <= time_s + 1e-9), default=0)
    return any(machine_stalled(r) for r in ticks[max(0, index - ticks_before):index + 1])


STALLS = [(5, True), (15, True), (25, False), (60, False)]  # ms, whether the session rides on


@pytest.mark.parametrize(("stall_ms", "rides"), STALLS)
def test_a_stall_rides_through_within_the_exo_link_budget_or_stops(loaded, tmp_path, stall_ms,
                                                                    rides):
    """The bundled rig_emulated (30 ms exo link, data age 30 ms) with the loop held up before a
    tick at 1 s: 5 and 15 ms ride through (the tick after follows the one before by 15 and
    25 ms), 25 and 60 ms stop the session before the late tick runs. No command ever goes out
    from data older than 30 ms. A session this machine stalled itself (a refusal not at the
    injected tick, or the hypervisor's steal or other processes in the stalled tick's interval,
    as the session's own probe reads them) is run again, at most three times; stalled all
    three times, the test skips and says so (it cannot test this here and now)."""
    machine = 0  # attempts this machine stalled itself, as the probe saw
    for attempt in range(3):
        devices = open_devices(loaded)
        folder = tmp_path / f"s{attempt}"
        summary = run_session(loaded, folder, duration_s=2.0, quiet=True, devices=devices,
                              injections=(Injection("stall", 1.0, stall_ms=stall_ms),))
        rig = summary["rig"]
        stops = [f["time_s"] for f in rig["faults"]]
        ticks = read_csv(folder / "ticks.csv")
        if rides and not stops:
            # The tick after the one that applied the stall (at 1 s) is the stalled one.
            row = ticks[next(i for i, r in enumerate(ticks) if float(r["time"]) >= 1.0) + 1]
            if not machine_stalled(row):
                break
            machine += 1
        elif not rides and stops and 1.0 <= stops[0] <= 1.03:
            break
        elif stops and stalled_before(ticks, stops[0]):
            machine += 1  # stopped elsewhere, the machine stalled just before: not the test's
    if machine == 3:
        pytest.skip("this machine stalled every attempt (the probe saw the hypervisor's steal "
                    "or other processes in the ticks before each stop)")
    assert all(float(r["data_age_ms"]) <= 30.0 for r in ticks)
    stall = [r for r in ticks if float(r["late_ms"]) > 1.0 and 1.0 <= float(r["time"]) <= 1.1]
    if rides:
        assert rig["outcome"] == "completed" and rig["lateness"]["refused"] is None, rig["faults"]
        assert float(row["late_ms"]) == pytest.approx(stall_ms, abs=3.0)
        assert int(row["skipped_before"]) == stall_ms // 10
        late = float(row["late_ms"]) > 5.0 or int(row["skipped_before"]) > 0
        assert bool(row["late_cause"]) == late  # 5 ms: woken ~4.5 ms late, not late
        if late:
            assert row["late_cause"] in LATE_CAUSES  # a held-up sleep: mostly "unexplained"
            assert rig["lateness"]["late_causes"][row["late_cause"]] >= 1
        assert rig["timing"]["late_ticks"] >= (stall_ms > 5)  # 5 ms: woken ~4.5 ms late
    else:
        assert rig["outcome"] == "fault"
        # The stalled tick never ran (a tick a little late from the machine itself may have).
        assert not [r for r in stall if float(r["late_ms"]) >= stall_ms]
        fault = rig["faults"][0]
        assert fault["code"] == "late_tick" and "Exo-H3 link allows 30 ms); cause: " in (
            fault["message"])
        assert fault["actions"] == ["no further pulses, Ll_stop sent", "exo motor-stopped"]
        assert float(ticks[-1]["time"]) <= fault["time_s"]  # the late tick never ran
        t0 = rig["t0_monotonic_s"]
        stim = devices.emulated["stimulator"]
        assert not [p for p in stim.pulses() if p.time_s - t0 > fault["time_s"] + 0.011]
        assert motor_stopped(devices.emulated["exo"])
