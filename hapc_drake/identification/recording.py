"""An isometric FES recording: CSV with `time` (s), `pulse_width` (µs) and `force` (N), one
muscle per file. Reading checks everything the fit relies on and names the file, the column,
the row and what is allowed; `find_segments` locates the protocol's three tests."""

from __future__ import annotations

import csv
import dataclasses as dc
import io
import math
from pathlib import Path

import numpy as np

from hapc_drake.config.typed_yaml import ConfigError, short

COLUMNS = {"time": "s", "pulse_width": "µs", "force": "N"}
MAX_GAP_S = 0.1          # samples at most this far apart (≥ 10 Hz): the stimulation is known
MAX_PULSE_WIDTH_US = 16000.0
MIN_FATIGUE_S = 30.0     # a continuous stimulation at least this long is the fatigue test
MIN_STEPS = 3            # staircase steps (distinct pulse widths) before the fatigue test
MIN_PROBES = 2           # recovery probes after the fatigue test


class RecordingError(ConfigError):
    """A recording that cannot be fitted; the message names file, column (None: the file as a
    whole, e.g. not readable), row and allowed."""

    def __init__(self, file: Path | str, column: str | None, problem: str,
                 row: int | None = None, line: int | None = None):
        where = "" if column is None else f"column '{column}'"
        if row is not None:
            where += f", row {row}" + (f" (line {line})" if line is not None else "")
        self.file, self.field, self.problem, self.row = str(file), column, problem, row
        ValueError.__init__(self, f"{file}: {where + ': ' if where else ''}{problem}")


def _text(file: Path) -> str:
    """The file's text, read as UTF-8 (a leading byte-order mark allowed); a RecordingError
    naming the file and the reason when it cannot be read or is not UTF-8 text."""
    try:
        data = file.read_bytes()
    except OSError as err:
        raise RecordingError(file, None, f"cannot be read: {err.strerror}") from None
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as err:
        line = data.count(b"\n", 0, err.start) + 1
        raise RecordingError(file, None, f"not UTF-8 text (byte 0x{data[err.start]:02x} on line "
                             f"{line}); save the recording as UTF-8 CSV") from None


@dc.dataclass(frozen=True)
class Recording:
    """Samples of one muscle's recording; row i is data row i + 1 of the file."""

    file: str
    time_s: np.ndarray
    pulse_width_us: np.ndarray
    force_n: np.ndarray | None   # None for a schedule (no force column)
    lines: np.ndarray            # file line number of each row (for messages)

    def __len__(self) -> int:
        return len(self.time_s)

    def trimmed(self, t_start: float = -math.inf, t_stop: float = math.inf) -> Recording:
        """The rows with t_start <= time < t_stop (e.g. to test a cut-short recording)."""
        keep = (self.time_s >= t_start) & (self.time_s < t_stop)
        force = None if self.force_n is None else self.force_n[keep]
        return dc.replace(self, time_s=self.time_s[keep], pulse_width_us=self.pulse_width_us[keep],
                          force_n=force, lines=self.lines[keep])


def _parse(file: Path, need: list[str]) -> tuple[dict[str, list[float]], list[int]]:
    """Numbers of the `need` columns and the line number of each data row."""
    try:
        rows = [(i + 1, r) for i, r in enumerate(csv.reader(io.StringIO(_text(file), newline="")))
                if r and not r[0].lstrip().startswith("#") and any(c.strip() for c in r)]
    except csv.Error as err:
        raise RecordingError(file, None, f"not a CSV file: {err}") from None
    allowed = ", ".join(f"{c} ({COLUMNS[c]})" for c in need)
    if not rows:
        raise RecordingError(file, "<header>", f"the file is empty; expected a header row with "
                             f"the columns {allowed}")
    header_line, header = rows[0]
    names = [h.strip() for h in header]
    for name in need:
        if name not in names:
            raise RecordingError(file, name, f"missing from the header {short(names)} (line "
                                 f"{header_line}); a recording needs the columns {allowed}")
        if names.count(name) > 1:
            raise RecordingError(file, name, f"appears {names.count(name)} times in the header")
    index = {name: names.index(name) for name in need}
    values: dict[str, list[float]] = {name: [] for name in need}
    lines = []
    for row, (line, fields) in enumerate(rows[1:], start=1):
        for name, col in index.items():
            if col >= len(fields) or not fields[col].strip():
                raise RecordingError(file, name, "empty; every row needs a number here",
                                     row, line)
            text = fields[col].strip()
            try:
                x = float(text)
            except ValueError:
                raise RecordingError(file, name, f"not a number: {short(text)}", row,
                                     line) from None
            if not math.isfinite(x):
                raise RecordingError(file, name, f"{text} is not allowed: every sample needs a "
                                     "finite number (drop or interpolate missing samples)",
                                     row, line)
            values[name].append(x)
        lines.append(line)
    return values, lines


def read_recording(file: Path | str, require_force: bool = True) -> Recording:
    """Read and check a recording (or, with require_force=False, a schedule).

    Raises FileNotFoundError, or RecordingError for a folder, an unreadable or non-UTF-8
    file, missing columns, non-numbers, NaN/inf, time that does not increase strictly, gaps
    over MAX_GAP_S, pulse widths outside [0, 16000] µs, and fewer than two rows.
    """
    file = Path(file)
    if file.is_dir():
        raise RecordingError(file, None, "is a folder; give the recording's CSV file")
    if not file.is_file():
        raise FileNotFoundError(f"{file}: no such file")
    need = list(COLUMNS) if require_force else ["time", "pulse_width"]
    values, lines = _parse(file, need)
    if len(lines) < 2:
        raise RecordingError(file, "time", f"{len(lines)} data row(s); need at least 2")
    t = np.asarray(values["time"])
    pw = np.asarray(values["pulse_width"])
    ln = np.asarray(lines)
    dt = np.diff(t)
    bad = np.flatnonzero(dt <= 0)
    if bad.size:
        i = int(bad[0]) + 1
        raise RecordingError(file, "time", f"{t[i]:g} s is not after the previous row's "
                             f"{t[i - 1]:g} s; time must increase strictly", i + 1, int(ln[i]))
    gap = np.flatnonzero(dt > MAX_GAP_S + 1e-9)
    if gap.size:
        i = int(gap[0]) + 1
        raise RecordingError(file, "time", f"gap of {dt[i - 1]:.3g} s after {t[i - 1]:g} s; "
                             f"samples must be at most {MAX_GAP_S} s apart (>= 10 Hz) so that "
                             "the stimulation in between is known", i + 1, int(ln[i]))
    out = np.flatnonzero((pw < 0) | (pw > MAX_PULSE_WIDTH_US))
    if out.size:
        i = int(out[0])
        raise RecordingError(file, "pulse_width", f"{pw[i]:g} µs is outside [0, "
                             f"{MAX_PULSE_WIDTH_US:g}] µs (0 = off)", i + 1, int(ln[i]))
    force = np.asarray(values["force"]) if require_force else None
    return Recording(str(file), t, pw, force, ln)


def write_recording(rec: Recording, file: Path | str) -> None:
    """CSV with time (s), pulse_width (µs) and force (N), the format `read_recording` reads."""
    with Path(file).open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["time", "pulse_width", "force"])
        force = rec.force_n if rec.force_n is not None else np.zeros(len(rec))
        for t, p, y in zip(rec.time_s, rec.pulse_width_us, force, strict=True):
            w.writerow([f"{t:.4f}", f"{p:g}", f"{y:.4f}"])


@dc.dataclass(frozen=True)
class Pulse:
    """One continuous stimulation: rows [start, stop), times (s) and median pulse width (µs)."""

    start: int
    stop: int
    t_start: float
    t_stop: float
    pulse_width_us: float

    @property
    def duration_s(self) -> float:
        return self.t_stop - self.t_start


@dc.dataclass(frozen=True)
class Segments:
    """The protocol's tests found in a recording: staircase steps, fatigue test, probes."""

    steps: list[Pulse]
    fatigue: Pulse
    probes: list[Pulse]
    t_start: float
    t_stop: float

    def spans(self) -> list[tuple[str, float, float]]:
        """(name, t0, t1) of the staircase, fatigue and recovery tests, for plots."""
        return [("staircase", self.t_start, self.fatigue.t_start),
                ("fatigue", self.fatigue.t_start, self.fatigue.t_stop),
                ("recovery", self.fatigue.t_stop, self.t_stop)]


def pulses(rec: Recording) -> list[Pulse]:
    """Maximal runs of rows with pulse width > 0; each lasts until the next row's time."""
    on = rec.pulse_width_us > 0
    edges = np.diff(np.concatenate([[0], on.astype(int), [0]]))
    starts, stops = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    dt_end = float(rec.time_s[-1] - rec.time_s[-2])
    t_after = np.append(rec.time_s, rec.time_s[-1] + dt_end)
    return [Pulse(int(a), int(b), float(t_after[a]), float(t_after[b]),
                  float(np.median(rec.pulse_width_us[a:b])))
            for a, b in zip(starts, stops, strict=True)]


def find_segments(rec: Recording) -> Segments:
    """The staircase, fatigue and recovery tests, found from the pulse-width pattern alone
    (so a recording from any stimulator works): the fatigue test is the longest continuous
    stimulation (>= MIN_FATIGUE_S); steps come before it, probes after it."""
    runs = pulses(rec)
    file = rec.file
    if not runs:
        raise RecordingError(file, "pulse_width", "is 0 in every row: the recording contains "
                             "no stimulation (see `hapc protocol identify` for the protocol)")
    longest = max(runs, key=lambda p: p.duration_s)
    if longest.duration_s < MIN_FATIGUE_S:
        raise RecordingError(
            file, "pulse_width", f"no fatigue test: the longest continuous stimulation lasts "
            f"{longest.duration_s:.1f} s (rows {longest.start + 1}-{longest.stop}); the fit needs "
            f"one of at least {MIN_FATIGUE_S:g} s (the protocol's lasts 180 s)")
    steps = [p for p in runs if p.t_stop <= longest.t_start]
    probes = [p for p in runs if p.t_start >= longest.t_stop]
    levels = sorted({round(p.pulse_width_us, 3) for p in steps})
    if len(levels) < MIN_STEPS:
        raise RecordingError(
            file, "pulse_width", f"no recruitment staircase: {len(levels)} distinct pulse "
            f"width(s) {levels} before the fatigue test (which starts at {longest.t_start:g} s); "
            f"the fit needs at least {MIN_STEPS} steps to find u_thr and u_sat")
    if len(probes) < MIN_PROBES:
        raise RecordingError(
            file, "pulse_width", f"no recovery test: {len(probes)} stimulation(s) after the "
            f"fatigue test (which ends at {longest.t_stop:g} s); the fit needs at least "
            f"{MIN_PROBES} probe pulses to see the recovery")
    dt_end = float(rec.time_s[-1] - rec.time_s[-2])
    return Segments(steps, longest, probes, float(rec.time_s[0]),
                    float(rec.time_s[-1] + dt_end))
