"""Incremental CSV recorder: survives SIGKILL up to the last second, never overwrites, flushes."""

import csv
import math
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

from hapc_drake.rig.recorder import IncrementalCsv, csv_text, format_cell

HEADER = ["i", "t"] + [f"c{j}" for j in range(58)]  # a ~60-column row, like the per-tick table

CHILD = textwrap.dedent(
    """
    import sys, time
    from hapc_drake.rig.recorder import IncrementalCsv
    header = ["i", "t"] + [f"c{j}" for j in range(58)]
    rec = IncrementalCsv(sys.argv[1], header, formats=["d", ".6f"] + [None] * 58)
    print("ready", flush=True)
    i = 0
    while True:
        rec.append([i, time.monotonic()] + [0.125 * j + i for j in range(58)])
        i += 1
        time.sleep(0.01)
    """
)


class FakeClock:
    """A clock that only moves when told."""

    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def read_lines(path) -> list[str]:
    return path.read_text().splitlines()


def test_sigkill_loses_at_most_the_last_second(tmp_path):
    path = tmp_path / "session.csv"
    proc = subprocess.Popen([sys.executable, "-c", CHILD, str(path)], stdout=subprocess.PIPE)
    try:
        assert proc.stdout.readline() == b"ready\n"
        time.sleep(1.5)
        t_kill = time.monotonic()  # CLOCK_MONOTONIC is system-wide: comparable with the child's
        proc.kill()
    finally:
        proc.kill()
        proc.wait(timeout=5)
        proc.stdout.close()
    data = path.read_bytes()
    lines = data.split(b"\n")
    complete = lines[:-1]  # whatever follows the last newline is at most one partial line
    assert complete[0].decode() == ",".join(HEADER)
    rows = list(csv.reader(line.decode() for line in complete[1:]))
    assert rows, "nothing was flushed within 1.5 s"
    for k, row in enumerate(rows):  # every complete line parses, rows are contiguous
        assert len(row) == 60 and int(row[0]) == k
        values = [float(v) for v in row[1:]]
        assert values[1:] == pytest.approx([0.125 * j + k for j in range(58)], rel=1e-5)
    last_t = float(rows[-1][1])
    # Flushed ≥ once per second while rows arrive: the newest row on disk is at most ~1 s
    # (+ one 10 ms row interval + scheduling slack on a busy machine) older than the kill.
    assert t_kill - last_t < 1.0 + 0.3, f"newest row {t_kill - last_t:.3f} s before the kill"


def test_refuses_to_overwrite(tmp_path):
    path = tmp_path / "old.csv"
    path.write_text("precious\n")
    with pytest.raises(FileExistsError, match="refusing to overwrite") as info:
        IncrementalCsv(path, ["a"])
    assert info.value.filename == str(path) and str(path) in str(info.value)
    assert path.read_text() == "precious\n"


def test_close_flushes_and_header_goes_out_at_once(tmp_path):
    clock = FakeClock()  # never advances: only close can flush the rows
    path = tmp_path / "r.csv"
    rec = IncrementalCsv(path, ["a", "b"], clock=clock)
    assert read_lines(path) == ["a,b"]
    for k in range(10):
        rec.append([k, 0.5 * k])
    assert read_lines(path) == ["a,b"] and rec.rows == 10
    rec.close()
    rec.close()  # idempotent
    assert read_lines(path) == ["a,b"] + [f"{k},{0.5 * k:g}" for k in range(10)]
    assert rec.closed
    with pytest.raises(ValueError, match="closed"):
        rec.append([1, 2])


def test_flushes_once_the_interval_has_passed(tmp_path):
    clock = FakeClock()
    path = tmp_path / "r.csv"
    with IncrementalCsv(path, ["t"], clock=clock) as rec:
        for k in range(100):  # 100 Hz for 0.99 s: all still buffered
            clock.t = k * 0.01
            rec.append([clock.t])
        assert len(read_lines(path)) == 1
        clock.t = 1.0
        rec.append([clock.t])  # 1 s since the header's flush: everything goes out
        assert len(read_lines(path)) == 102
        clock.t = 1.5
        assert not rec.flush_if_due()
        clock.t = 2.0
        rec.append([2.0])
        assert len(read_lines(path)) == 103
    assert len(read_lines(path)) == 103


def test_formatting_and_quoting(tmp_path):
    assert format_cell(math.pi) == "3.14159" and format_cell(1e-7) == "1e-07"
    assert format_cell(np.float64(2.5)) == "2.5" and format_cell(np.float32(0.1)) == "0.1"
    assert format_cell(123456789) == "123456789" and format_cell(np.int64(-7)) == "-7"
    assert format_cell(True) == "1" and format_cell(np.bool_(False)) == "0"
    assert [format_cell(v) for v in (math.nan, math.inf, -math.inf)] == ["nan", "inf", "-inf"]
    assert format_cell(math.pi, ".3f") == "3.142" and format_cell(math.pi, digits=3) == "3.14"
    assert csv_text("plain") == "plain" and csv_text('a,"b"') == '"a,""b"""'
    path = tmp_path / "f.csv"
    with IncrementalCsv(path, ["n", "x", "label", "pre"], formats=["d", ".9g", None, None]) as rec:
        rec.append([3, 1 / 3, "stance, left", "0x1F"])
    rows = list(csv.reader(read_lines(path)))
    assert rows == [["n", "x", "label", "pre"], ["3", "0.333333333", "stance, left", "0x1F"]]


def test_rejects_bad_rows_and_headers(tmp_path):
    with pytest.raises(ValueError, match="duplicate"):
        IncrementalCsv(tmp_path / "a.csv", ["x", "x"])
    with pytest.raises(ValueError, match="formats"):
        IncrementalCsv(tmp_path / "b.csv", ["x", "y"], formats=["d"])
    with IncrementalCsv(tmp_path / "c.csv", ["x", "y"]) as rec, pytest.raises(ValueError):
        rec.append([1.0])


def test_fsync_in_the_background(tmp_path):
    clock = FakeClock()
    path = tmp_path / "s.csv"
    with IncrementalCsv(path, ["t"], fsync=True, clock=clock) as rec:
        for k in range(250):
            clock.t = k * 0.01
            rec.append([clock.t])
    assert len(read_lines(path)) == 251


def test_per_row_cost_at_100_hz(tmp_path):
    """~60 floats per row: ≈ 14 µs per row for Python floats, ≈ 19 µs for np.float64 on the
    development machine (a flushing row ≈ 0.1 ms); assert a loose bound for busy machines."""
    clock = FakeClock()
    rows = np.random.default_rng(0).normal(size=(1000, 60)).tolist()
    with IncrementalCsv(tmp_path / "cost.csv", [f"c{j}" for j in range(60)], clock=clock) as rec:
        t = time.perf_counter()
        for k, row in enumerate(rows):
            clock.t = k * 0.01  # 100 Hz wall time: a flush every 100 rows
            rec.append(row)
        per_row = (time.perf_counter() - t) / len(rows)
    assert per_row < 1e-3, f"{per_row * 1e6:.0f} µs per row"
