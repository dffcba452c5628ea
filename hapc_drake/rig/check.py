"""`hapc rig check`: before a session, whether this machine keeps the scenario's rate inside the
devices' budgets, whether the devices are there and answering, and the scenario's safety caps
in words; then one verdict line."""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from hapc_drake import ceilings
from hapc_drake.body.exo_h3 import H3_TORQUE_LIMIT_NM
from hapc_drake.config.scenario import LoadedScenario
from hapc_drake.rig.drivers.exo_h3 import FIRST_READING_TIMEOUT_S
from hapc_drake.rig.lateness import LatenessPolicy, budgets_for
from hapc_drake.rig.realtime import claim_realtime
from hapc_drake.rig.runner import RunStats, TickStart, run_realtime
from hapc_drake.rig.safety import RM3_LL_MAX_POINT_US
from hapc_drake.rig.session import idle_controller
from hapc_drake.rig.station import open_devices
from hapc_drake.rig.tick_probe import TickProbe

SHOWN_CHARS = 200  # of a device's error message, in a problem


@dataclass
class CheckReport:
    """What the check found: sections of (label, text) lines, and the problems."""

    timing: list[tuple[str, str]] = field(default_factory=list)
    devices: list[tuple[str, str]] = field(default_factory=list)
    caps: list[tuple[str, str]] = field(default_factory=list)
    problems: list[str] = field(default_factory=list)

    @property
    def verdict(self) -> str:
        """The one line the operator reads last."""
        if not self.problems:
            return "verdict: READY: the timing, the devices and the caps are as the session needs"
        return "verdict: NOT READY: " + "; ".join(self.problems)

    def lines(self) -> list[str]:
        """The report as printed."""
        out = []
        for title, rows in (("timing", self.timing), ("devices", self.devices),
                            ("safety caps", self.caps)):
            out.append(f"{title}:")
            out += [f"  {label}: {text}" for label, text in rows]
        out.append(self.verdict)
        return out


def timing_test(loaded: LoadedScenario, duration_s: float, report: CheckReport,
                clock: Callable[[], float] = time.monotonic) -> RunStats:
    """Run the controller's tick at the scenario's rate for `duration_s` under the session's
    real-time settings, and judge every tick by the session's lateness policy (counting what
    it would have refused rather than stopping)."""
    s = loaded.scenario
    period = 1.0 / s.controller.rate_hz
    simulator = idle_controller(loaded)  # compiled kernels loaded before the clock starts
    context = simulator.get_mutable_context()
    policy = LatenessPolicy(budgets_for(s.rig))
    refusals: list[str] = []

    probe: TickProbe | None = None  # opened in the loop's thread, after realtime

    def admit(tick: TickStart) -> bool:
        why = policy.admit(tick, probe.share(), period)
        if why is not None:
            refusals.append(why)
        return True  # keep measuring

    offset = context.get_time()

    def step(n: int, _: float) -> None:
        simulator.AdvanceTo(offset + (n + 1) * period)

    realtime = claim_realtime(s.rig.realtime)
    probe = TickProbe()
    try:
        stats = run_realtime(step, period, duration_s, clock=clock, admit=admit)
    finally:
        probe.close()
        realtime.release()
    late = policy.report(0.0)
    causes = ", ".join(f"{k} {v}" for k, v in late["late_causes"].items() if v) or "none late"
    report.timing += [
        ("rate", f"{s.controller.rate_hz:g} Hz for {duration_s:g} s: {stats.ticks} ticks"),
        ("late ticks", f"{stats.late_ticks} (slots skipped {stats.skipped_ticks}); most in "
                       f"{s.rig.late_window_s:g} s: {late['late_window']['most_late_in_window']} "
                       f"of {s.rig.late_ticks_allowed} allowed"),
        ("late ticks by cause", causes),
        ("lateness", f"p99 {1e3 * stats.late_p99_s:.2f} ms, worst {1e3 * stats.late_max_s:.2f} "
                     "ms"),
        ("tick latency", f"p50 {1e3 * stats.latency_p50_s:.2f} ms, p99 "
                         f"{1e3 * stats.latency_p99_s:.2f} ms, worst "
                         f"{1e3 * stats.latency_max_s:.2f} ms"),
        ("Exo-H3 link", f"longest interval between ticks {late['exo_link']['worst_ms']:.1f} ms "
                        f"of the {late['exo_link']['limit_ms']:.0f} ms allowed"),
        ("real time", f"{realtime.scheduling}; memory {realtime.memory}; {realtime.cpu}")]
    if refusals:
        report.problems.append(f"{len(refusals)} tick(s) would have stopped a session "
                               f"({refusals[0]})")
    return stats


def device_check(loaded: LoadedScenario, emulate: set[str], stimulator_port: str | None,
                 can_channel: str | None, report: CheckReport) -> None:
    """Open the devices as a session would, ask them who they are, and close them safely."""
    rig = loaded.scenario.rig
    try:
        devices = open_devices(loaded, emulate, stimulator_port, can_channel)
    except Exception as err:  # a device not there is the check's finding, not a crash
        report.devices.append(("opening", f"failed: {err}"))
        report.problems.append(f"the devices did not open ({str(err)[:SHOWN_CHARS]})")
        return
    try:
        emulated = sorted(devices.emulated)
        tag = {d: " (emulated)" if d in emulated else "" for d in ("stimulator", "exo")}
        stim = devices.stimulator
        try:
            major, minor, patch = stim.get_version()
            battery = stim.get_battery_percent()
            port = "a pseudo-terminal" if "stimulator" in emulated else (
                stimulator_port or rig.stimulator.port)
            report.devices.append((f"RehaMove3{tag['stimulator']}", f"{port}: version "
                                   f"{major}.{minor}.{patch}, id {stim.get_device_id()}, "
                                   f"battery {battery} %"))
            if battery < 20:
                report.problems.append(f"the RehaMove3's battery is at {battery} %")
        except Exception as err:
            report.devices.append((f"RehaMove3{tag['stimulator']}", f"not answering: {err}"))
            report.problems.append("the RehaMove3 does not answer")
        reading = devices.exo.wait_for_reading(FIRST_READING_TIMEOUT_S)
        bus = "virtual (emulated)" if "exo" in emulated else \
            f"{rig.exo.interface} {can_channel or rig.exo.channel}"
        if reading is None:
            report.devices.append((f"Exo-H3{tag['exo']}", f"{bus}: no status cycle within 1 s"))
            report.problems.append("the Exo-H3 sends no status")
        else:
            angles = ", ".join(f"{a:.0f}" for a in np.rad2deg(reading.angles_rad))
            report.devices.append((f"Exo-H3{tag['exo']}",
                                   f"{bus}: status every 10 ms, battery {reading.battery_v:.1f} "
                                   f"V, joints {angles}° (right hip, knee, left hip, knee)"))
    finally:
        for _, stop in devices.shutdown_steps():
            try:
                stop()
            except Exception as err:
                report.problems.append(f"shutting the devices down: {str(err)[:SHOWN_CHARS]}")


def safety_caps(loaded: LoadedScenario, report: CheckReport) -> None:
    """The limits this scenario and subject put on the session, in words."""
    s, subject = loaded.scenario, loaded.subject
    rig = s.rig
    current = min(rig.stimulator.current_ma, rig.stimulator.current_cap_ma, ceilings.CURRENT_MA)
    top = min(rig.stimulator.current_cap_ma, ceilings.CURRENT_MA)
    for channel in s.channels:
        cap = subject.muscles[channel].pw_cap_us
        widest = min(cap, RM3_LL_MAX_POINT_US, ceilings.widest_pulse_us(current))
        at_top = min(cap, RM3_LL_MAX_POINT_US, ceilings.widest_pulse_us(top))
        report.caps.append((channel, f"widest pulse {widest:.0f} µs: {current * widest / 1e3:.1f} "
                                     f"µC per phase at {current:g} mA; at the {top:g} mA current "
                                     f"cap {at_top:.0f} µs, {top * at_top / 1e3:.1f} µC (ceiling "
                                     f"{ceilings.CHARGE_PER_PHASE_UC:g} µC)"))
    report.caps += [
        ("current", f"{rig.stimulator.current_ma:g} mA per pulse phase, no file or flag above "
                    f"{min(rig.stimulator.current_cap_ma, ceilings.CURRENT_MA):g} mA"),
        ("exo torque", f"at most {min(s.controller.exo_torque_limit_nm, H3_TORQUE_LIMIT_NM):g} "
                       f"N·m per joint (the H3 clamps at {H3_TORQUE_LIMIT_NM:g}); within "
                       f"{rig.exo.range_margin_deg:g}° of a range stop only torque inwards"),
        ("stale data", f"no command from exo data older than "
                       f"{1e3 * rig.exo.stale_after_s:.0f} ms; the session stops before a tick "
                       f"more than {1e3 * rig.exo.stale_after_s:.0f} ms after the one before, or "
                       f"on more than {rig.late_ticks_allowed} late ticks in "
                       f"{rig.late_window_s:g} s"),
        ("start", f"pulse widths and torques ramp in over {rig.stimulator.ramp_s:g} s")]


def run_check(loaded: LoadedScenario, *, duration_s: float, emulate: set[str],
              stimulator_port: str | None = None, can_channel: str | None = None
              ) -> CheckReport:
    """The whole check: devices, caps, then the timing test (devices closed by then)."""
    report = CheckReport()
    device_check(loaded, emulate, stimulator_port, can_channel, report)
    safety_caps(loaded, report)
    stats = timing_test(loaded, duration_s, report)
    if stats.ticks == 0 or not math.isfinite(stats.late_max_s):
        report.problems.append("the timing test ran no tick")
    return report
