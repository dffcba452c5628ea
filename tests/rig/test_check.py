"""`hapc rig check`: the pre-session check on emulated devices, on devices that are not there,
and its caps in words against hand-derived charges."""

import re

from hapc_drake.cli.main import main
from hapc_drake.config.scenario import load_scenario
from hapc_drake.rig.check import CheckReport, safety_caps


def test_the_caps_in_words_carry_the_hand_derived_charges():
    # pilot's 800 µs caps at rig_emulated's 25 mA: 800 · 25 / 1000 = 20 µC per phase; at the
    # 40 mA current cap the 40 µC ceiling allows 1000 µs, so the 800 µs cap holds: 32 µC.
    report = CheckReport()
    safety_caps(load_scenario("rig_emulated"), report)
    caps = dict(report.caps)
    assert caps["quadriceps_r"] == ("widest pulse 800 µs: 20.0 µC per phase at 25 mA; at the "
                                    "40 mA current cap 800 µs, 32.0 µC (ceiling 40 µC)")
    assert caps["exo torque"].startswith("at most 50 N·m per joint")
    assert "older than 30 ms" in caps["stale data"]
    assert "more than 100 late ticks in 10 s" in caps["stale data"]


def test_verdict_names_every_problem():
    report = CheckReport()
    assert report.verdict.startswith("verdict: READY")
    report.problems += ["the Exo-H3 sends no status", "the RehaMove3's battery is at 10 %"]
    assert report.verdict == ("verdict: NOT READY: the Exo-H3 sends no status; the RehaMove3's "
                              "battery is at 10 %")
    assert report.lines()[-1] == report.verdict


def test_check_on_emulated_devices(capsys):
    code = main(["rig", "check", "rig_emulated", "--duration", "1"])
    out = capsys.readouterr().out
    lines = out.splitlines()
    for section in ("timing:", "devices:", "safety caps:"):
        assert section in lines
    assert "  rate: 100 Hz for 1 s: " in out
    causes = next(ln for ln in lines if ln.startswith("  late ticks by cause: "))
    assert causes == "  late ticks by cause: none late" or re.fullmatch(
        r"  late ticks by cause: (paging|vm|machine|threads|step|unexplained) \d+(, .+)?", causes)
    assert "RehaMove3 (emulated): a pseudo-terminal: version " in out and "battery 100 %" in out
    assert "Exo-H3 (emulated): virtual (emulated): status every 10 ms, battery 24.0 V" in out
    verdict = lines[-1]
    # a stall of this shared machine in the timing test is a finding, said as such
    assert (code, verdict) == (0, "verdict: READY: the timing, the devices and the caps are as "
                                  "the session needs") or (
        code == 1 and verdict.startswith("verdict: NOT READY: ")
        and "would have stopped a session" in verdict)


def test_check_without_the_devices_is_not_ready(capsys, tmp_path):
    # The real rig's devices are not on this machine: a stimulator port that does not exist.
    code = main(["rig", "check", "rig", "--duration", "0.5", "--stimulator-port",
                 str(tmp_path / "no-such-port")])
    out = capsys.readouterr().out
    assert code == 1
    assert "  opening: failed: " in out
    assert out.splitlines()[-1].startswith("verdict: NOT READY: the devices did not open (")


def test_a_second_scenario_is_only_for_check(capsys):
    assert main(["rig", "rig_emulated", "extra"]) == 2
    assert "only `hapc rig check` takes a second one" in capsys.readouterr().err
