"""The §III-C identification schedule: staircase, fatigue test, recovery test, as CSV."""

import csv

import numpy as np
import pytest

from hapc_drake.cli.main import main
from hapc_drake.identification.protocol import ProtocolSpec, make_schedule
from hapc_drake.identification.recording import find_segments, read_recording


def on_runs(pw: np.ndarray, dt: float) -> list[tuple[float, float, float]]:
    """(start s, duration s, pulse width µs) of each stimulation."""
    edges = np.diff(np.concatenate([[0], (pw > 0).astype(int), [0]]))
    starts, stops = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    return [(a * dt, (b - a) * dt, float(pw[a])) for a, b in zip(starts, stops, strict=True)]


def test_schedule_follows_the_paper():
    s = make_schedule()
    dt = 0.01
    assert np.allclose(np.diff(s.time_s), dt)
    runs = on_runs(s.pulse_width_us, dt)
    steps, fatigue, probes = runs[:16], runs[16], runs[17:]
    assert [w for _, _, w in steps] == [50.0 * k for k in range(1, 17)]   # 50 µs … 800 µs
    assert all(d == pytest.approx(4.0) for _, d, _ in steps)
    gaps = np.diff([t for t, _, _ in steps]) - 4.0
    assert np.allclose(gaps, 20.0)                                        # 20 s rest
    assert fatigue[1] == pytest.approx(180.0) and fatigue[2] == 800.0
    assert fatigue[0] == pytest.approx(steps[-1][0] + 24.0)               # after the last rest
    assert len(probes) == 10 and all(d == pytest.approx(1.0) for _, d, _ in probes)
    starts = np.array([t for t, _, _ in probes])
    assert starts[0] - (fatigue[0] + 180.0) == pytest.approx(10.0)        # 10 s rest first
    assert np.allclose(np.diff(starts), 11.0)
    assert s.duration_s == pytest.approx(5 + 16 * 24 + 180 + 120)         # 689 s
    assert set(s.segment) == {"staircase", "fatigue", "recovery"}


def test_schedule_options_and_bad_settings():
    s = make_schedule(ProtocolSpec(saturation_us=650, max_us=700, step_us=100, rate_hz=50))
    runs = on_runs(s.pulse_width_us, 0.02)
    assert [w for _, _, w in runs[:7]] == [100.0 * k for k in range(1, 8)]
    assert all(w == 650.0 for _, _, w in runs[7:])
    with pytest.raises(ValueError, match="step_us"):
        make_schedule(ProtocolSpec(step_us=0))


def test_protocol_command_writes_a_schedule_the_reader_accepts(tmp_path, capsys):
    out = tmp_path / "sched.csv"
    assert main(["protocol", "identify", "--out", str(out)]) == 0
    assert "689 s" in capsys.readouterr().out
    with out.open() as f:
        assert next(csv.reader(f)) == ["time", "pulse_width", "segment"]
    sched = read_recording(out, require_force=False)
    assert len(sched) == 68900 and sched.force_n is None
    seg = find_segments(sched)
    assert len(seg.steps) == 16 and len(seg.probes) == 10
    assert seg.fatigue.duration_s == pytest.approx(180.0)
    # Never overwritten without --force.
    before = out.read_bytes()
    assert main(["protocol", "identify", "--out", str(out)]) == 2
    assert "exists" in capsys.readouterr().err and out.read_bytes() == before
    assert main(["protocol", "identify", "--out", str(out), "--force", "--rate-hz", "50"]) == 0
    assert len(read_recording(out, require_force=False)) == 34450
    assert main(["protocol", "identify", "--out", str(out), "--force", "--step-us", "-5"]) == 2
    assert "argument --step-us: must be a finite number in [1, 500]" in capsys.readouterr().err
