"""Reading a recording: every bad input stops with the file, the column, the row and what is
allowed; recordings without the protocol's tests are refused before fitting."""

from pathlib import Path

import numpy as np
import pytest

from hapc_drake.cli.main import main
from hapc_drake.config.subject import MuscleParams
from hapc_drake.config.typed_yaml import ConfigError
from hapc_drake.identification.preprocess import prepare
from hapc_drake.identification.protocol import ProtocolSpec, make_schedule
from hapc_drake.identification.recording import (
    Recording,
    RecordingError,
    find_segments,
    read_recording,
    write_recording,
)
from hapc_drake.identification.synthetic import QUICK_SPEC, synthetic_recording


@pytest.fixture(scope="module")
def good(tmp_path_factory) -> Path:
    """A valid quick-protocol recording on disk."""
    file = tmp_path_factory.mktemp("rec") / "good.csv"
    rec = synthetic_recording(MuscleParams(), noise_n=2.0, schedule=make_schedule(QUICK_SPEC))
    write_recording(rec, file)
    return file


def edited(good: Path, tmp_path: Path, edit) -> Path:
    """A copy of the good recording with its lines changed by `edit(lines)`."""
    lines = good.read_text().splitlines()
    edit(lines)
    file = tmp_path / "bad.csv"
    file.write_text("\n".join(lines) + "\n")
    return file


def error_of(file: Path) -> RecordingError:
    with pytest.raises(RecordingError) as info:
        find_segments(read_recording(file))
    assert isinstance(info.value, ConfigError)  # the CLI reports it as a config error
    assert str(file) in str(info.value)
    return info.value


def test_good_recording_reads_and_has_the_three_tests(good):
    rec = read_recording(good)
    assert len(rec) == 319 * 50 and rec.force_n is not None
    seg = find_segments(rec)
    assert len(seg.steps) == 8 and len(seg.probes) == 6
    assert seg.fatigue.duration_s == pytest.approx(120.0)
    assert rec.lines[0] == 2  # header is line 1
    data = prepare(rec)  # on its own 50 Hz grid: every sample kept as it is
    assert data.dt_s == pytest.approx(0.02) and data.mask.all()
    assert np.array_equal(data.pulse_width_us, rec.pulse_width_us)
    assert np.array_equal(data.force_n, rec.force_n)


def test_comments_extra_columns_and_column_order_are_accepted(good, tmp_path):
    def edit(lines):
        rows = [line.split(",") for line in lines]
        lines[:] = ["# recorded on the M-Gait, 25 Hz 25 mA"] + [
            ",".join([r[2], "x" if i else "note", r[0], r[1]]) for i, r in enumerate(rows)]
    rec = read_recording(edited(good, tmp_path, edit))
    assert np.allclose(rec.force_n, read_recording(good).force_n)


@pytest.mark.parametrize("column", ["time", "pulse_width", "force"])
def test_missing_column(good, tmp_path, column):
    def edit(lines):
        lines[0] = lines[0].replace(column, "other")
    err = error_of(edited(good, tmp_path, edit))
    assert f"column '{column}'" in str(err) and "missing" in str(err)
    assert "time (s), pulse_width (µs), force (N)" in str(err)


def test_non_monotonic_time(good, tmp_path):
    def edit(lines):
        lines[11] = lines[9]  # data row 11 repeats row 9's time
    err = error_of(edited(good, tmp_path, edit))
    assert "column 'time', row 11 (line 12)" in str(err)
    assert "increase strictly" in str(err)


@pytest.mark.parametrize("text", ["nan", "NaN", "inf"])
def test_nan_or_inf_force(good, tmp_path, text):
    def edit(lines):
        t, p, _ = lines[500].split(",")
        lines[500] = f"{t},{p},{text}"
    err = error_of(edited(good, tmp_path, edit))
    assert "column 'force', row 500 (line 501)" in str(err) and "finite" in str(err)


def test_not_a_number_and_empty_field(good, tmp_path):
    def letters(lines):
        t, _, f = lines[3].split(",")
        lines[3] = f"{t},ten,{f}"
    assert "column 'pulse_width', row 3 (line 4): not a number: 'ten'" in str(
        error_of(edited(good, tmp_path, letters)))

    def short(lines):
        lines[7] = lines[7].rsplit(",", 1)[0]
    assert "column 'force', row 7 (line 8): empty" in str(error_of(edited(good, tmp_path, short)))


def test_empty_file_gap_and_pulse_width_range(good, tmp_path):
    empty = tmp_path / "empty.csv"
    empty.write_text("")
    assert "empty" in str(error_of(empty))

    def gap(lines):
        del lines[100:140]  # 0.8 s without samples
    err = error_of(edited(good, tmp_path, gap))
    assert "column 'time', row 100 (line 101): gap of 0.82 s" in str(err)
    assert "at most 0.1 s apart" in str(err)

    def negative(lines):
        t, _, f = lines[20].split(",")
        lines[20] = f"{t},-50,{f}"
    err = error_of(edited(good, tmp_path, negative))
    assert "column 'pulse_width', row 20" in str(err) and "outside [0, 16000]" in str(err)
    with pytest.raises(FileNotFoundError):
        read_recording(tmp_path / "absent.csv")


def recording(spec: ProtocolSpec, **trim) -> Recording:
    return synthetic_recording(MuscleParams(), noise_n=1.0, schedule=make_schedule(spec)
                               ).trimmed(**trim)


def test_recordings_without_the_needed_tests():
    quick = QUICK_SPEC
    staircase_only = recording(quick, t_stop=110.0)
    with pytest.raises(RecordingError, match="no fatigue test: the longest continuous "
                       "stimulation lasts 4.0 s"):
        find_segments(staircase_only)
    fatigue_start = quick.baseline_s + 8 * (quick.step_on_s + quick.step_rest_s)
    no_staircase = recording(quick, t_start=fatigue_start - 30.0)
    with pytest.raises(RecordingError, match="no recruitment staircase: 2 distinct"):
        find_segments(no_staircase)
    no_recovery = recording(quick, t_stop=fatigue_start + 125.0)
    with pytest.raises(RecordingError, match="no recovery test: 0 stimulation"):
        find_segments(no_recovery)
    off = recording(ProtocolSpec(rate_hz=20)).trimmed(t_stop=4.0)
    with pytest.raises(RecordingError, match="no stimulation"):
        find_segments(off)


def test_the_command_reports_bad_recordings_cleanly(good, tmp_path, capsys):
    def edit(lines):
        lines[0] = "time,pw,force"
    bad = edited(good, tmp_path, edit)
    assert main(["identify", str(bad), "--muscle", "quadriceps_r",
                 "--subject", str(tmp_path / "s.yaml")]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"hapc: error: {bad}: column 'pulse_width': missing")
    assert not (tmp_path / "s.yaml").exists()


def test_fast_recordings_are_averaged_onto_the_model_grid():
    spec = ProtocolSpec(rate_hz=1000.0, fatigue_s=40.0, recovery_s=33.0, max_us=300.0)
    fast = synthetic_recording(MuscleParams(), noise_n=0.0, schedule=make_schedule(spec))
    data = prepare(fast)
    assert data.dt_s == pytest.approx(0.01) and data.mask.all()
    assert len(data.time_s) == pytest.approx(len(fast) / 10, abs=1)
    on_fast = (fast.pulse_width_us > 0).mean()
    assert (data.pulse_width_us > 0).mean() == pytest.approx(on_fast, abs=1e-3)
