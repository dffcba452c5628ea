"""Real-time runner: hold a fixed tick period against the wall clock, and shut down cleanly.

`run_realtime` calls a step function on an absolute schedule (tick n due at t0 + n·period, so
no drift accumulates), skips the slots a stall held it past, and measures each tick's lateness
and latency. `stop_on_signals` turns SIGINT/SIGTERM into a stop flag so a Ctrl-C never raises
inside a device write, and `shutdown_guard` runs the devices' stop callbacks on every exit path.
Plain Python, no Drake; the clock and sleep are injectable so tests can run on a fake clock.
"""

from __future__ import annotations

import logging
import math
import signal
import threading
import time
from array import array
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field

import numpy as np

log = logging.getLogger(__name__)

DEFAULT_PERIOD_S = 0.01
"""The rig's control period: 100 Hz."""
DEFAULT_SPIN_S = 0.0005
"""Final busy-wait before a tick's due time (≤ 0.5 ms), after a coarse `sleep`."""
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)
"""Signals `stop_on_signals` turns into a graceful stop."""

LATE_AFTER_S = 0.005
"""A tick is late when its work starts more than this after it was due (half the 100 Hz period:
its data then lie nearer the next slot than its own), or when slots before it were skipped."""

_TICK_FIELDS = ("due_s", "start_s", "end_s", "late_s", "gap_s")


@dataclass(frozen=True)
class TickStart:
    """A tick about to run (clock seconds): what the lateness policy judges before any device
    hears from it.

    `n` is the schedule slot it runs; `skipped_before` the slots given up just before it (their
    due time passed while the loop was held up: they are never run, so no burst of late
    commands follows a stall); `late_s` how long after the first of those slots was due the work
    starts; `gap_s` the time since the previous tick started (0 for the first).
    """

    n: int
    due_s: float
    start_s: float
    late_s: float
    gap_s: float
    skipped_before: int

    @property
    def late(self) -> bool:
        """Whether this tick counts as late (see LATE_AFTER_S)."""
        return self.skipped_before > 0 or self.late_s > LATE_AFTER_S


@dataclass(frozen=True)
class TickTiming(TickStart):
    """Timing of one executed tick: its start, and when its step ended."""

    end_s: float = math.nan

    @property
    def latency_s(self) -> float:
        """Latency: step end − the due time of its slot (what the devices see)."""
        return self.end_s - self.due_s


def _percentile(values: np.ndarray, q: float) -> float:
    """NumPy's default (linear-interpolation) percentile, NaN when there are no values."""
    return float(np.percentile(values, q)) if values.size else math.nan


@dataclass
class RunStats:
    """Per-tick timing rows (compact columns) and their summary; fills up during a run.

    Rows are stored as float/int arrays (≈ 56 B per tick, ≈ 20 MB per hour at 100 Hz) rather
    than objects. One vocabulary: a *late tick* ran late (TickStart.late); a *skipped tick* is
    a slot that never ran because the loop was held up past it.
    """

    period_s: float = DEFAULT_PERIOD_S
    n: array = field(default_factory=lambda: array("q"))
    due_s: array = field(default_factory=lambda: array("d"))
    start_s: array = field(default_factory=lambda: array("d"))
    end_s: array = field(default_factory=lambda: array("d"))
    late_s: array = field(default_factory=lambda: array("d"))
    gap_s: array = field(default_factory=lambda: array("d"))
    skipped_before: array = field(default_factory=lambda: array("q"))
    late_ticks: int = 0  # executed ticks that ran late (TickStart.late), counted as they come
    skipped_ticks: int = 0  # slots never run because the loop was held up past them

    def add(self, t: TickTiming) -> None:
        """Append one tick's timing."""
        self.n.append(t.n)
        for name in _TICK_FIELDS:
            getattr(self, name).append(getattr(t, name))
        self.skipped_before.append(t.skipped_before)
        self.late_ticks += t.late
        self.skipped_ticks += t.skipped_before

    def row(self, i: int) -> TickTiming:
        """The i-th executed tick."""
        return TickTiming(self.n[i], self.due_s[i], self.start_s[i], self.late_s[i],
                          self.gap_s[i], self.skipped_before[i], self.end_s[i])

    def rows(self) -> Iterator[TickTiming]:
        """Every executed tick in order."""
        return (self.row(i) for i in range(len(self.n)))

    def columns(self) -> dict[str, np.ndarray]:
        """The rows as NumPy columns (copies), with the latency, for tables."""
        cols = {"n": np.array(self.n, dtype=np.int64)}
        for name in _TICK_FIELDS:
            cols[name] = np.array(getattr(self, name), dtype=float)
        cols["latency_s"] = cols["end_s"] - cols["due_s"]
        cols["skipped_before"] = np.array(self.skipped_before, dtype=np.int64)
        return cols

    @property
    def ticks(self) -> int:
        """Executed ticks."""
        return len(self.n)

    def _latencies(self) -> np.ndarray:
        """Latency per executed tick (s)."""
        return np.array(self.end_s, dtype=float) - np.array(self.due_s, dtype=float)

    def _late(self) -> np.ndarray:
        """Lateness per executed tick (s)."""
        return np.array(self.late_s, dtype=float)

    @property
    def latency_p50_s(self) -> float:
        """Median latency (s)."""
        return _percentile(self._latencies(), 50.0)

    @property
    def latency_p99_s(self) -> float:
        """99th-percentile latency (s), linear interpolation."""
        return _percentile(self._latencies(), 99.0)

    @property
    def latency_max_s(self) -> float:
        """Worst latency (s)."""
        lat = self._latencies()
        return float(lat.max()) if lat.size else math.nan

    @property
    def late_p99_s(self) -> float:
        """99th-percentile lateness (s)."""
        return _percentile(self._late(), 99.0)

    @property
    def late_max_s(self) -> float:
        """Worst lateness (s)."""
        late = self._late()
        return float(late.max()) if late.size else math.nan

    @property
    def jitter_std_s(self) -> float:
        """Jitter: population standard deviation of the lateness (s)."""
        late = self._late()
        return float(late.std()) if late.size else math.nan

    def summary(self) -> dict[str, float | int]:
        """The summary numbers, JSON-ready."""
        return {
            "period_s": self.period_s,
            "ticks": self.ticks,
            "late_ticks": self.late_ticks,
            "skipped_ticks": self.skipped_ticks,
            "late_p99_s": self.late_p99_s,
            "late_max_s": self.late_max_s,
            "latency_p50_s": self.latency_p50_s,
            "latency_p99_s": self.latency_p99_s,
            "latency_max_s": self.latency_max_s,
            "jitter_std_s": self.jitter_std_s,
        }


def sleep_until(
    due_s: float,
    clock: Callable[[], float] = time.monotonic,
    sleep: Callable[[float], None] = time.sleep,
    spin_s: float = DEFAULT_SPIN_S,
) -> None:
    """Wait until `clock()` ≥ `due_s`: coarse `sleep` to `spin_s` before, then busy-wait.

    The OS sleep wakes up late by up to ~0.1 ms (timer slack, scheduling); stopping it
    `spin_s` early and spinning on the clock for the rest puts the start within microseconds of
    the due time, at the cost of ≤ `spin_s` of CPU per tick (5 % of a core at 0.5 ms / 10 ms).
    With `spin_s` = 0 it only sleeps, in a loop until due (what a fake clock needs).
    """
    remaining = due_s - clock()
    if remaining > spin_s:
        sleep(remaining - spin_s)
    if spin_s <= 0.0:
        while (remaining := due_s - clock()) > 0.0:
            sleep(remaining)
        return
    while clock() < due_s:
        pass


def latest_due_slot(n: int, now_s: float, t0_s: float, period_s: float) -> int:
    """The slot to run when slot `n` is due and the clock reads `now_s`: `n`, or, when the loop
    was held up past later slots' due times, the latest of them (those before it are skipped)."""
    m = max(n, math.floor((now_s - t0_s) / period_s))
    while m > n and t0_s + m * period_s > now_s:  # guard the floor against rounding
        m -= 1
    while t0_s + (m + 1) * period_s <= now_s:
        m += 1
    return m


def _max_slots(duration_s: float | None, period_s: float) -> int | None:
    """Number of schedule slots in `duration_s` (slots due before t0 + duration), or None."""
    if duration_s is None:
        return None
    return max(0, math.ceil(duration_s / period_s - 1e-9))


def run_realtime(
    step: Callable[[int, float], None],
    period_s: float = DEFAULT_PERIOD_S,
    duration_s: float | None = None,
    should_stop: Callable[[], bool] = lambda: False,
    on_tick_end: Callable[[TickTiming], None] | None = None,
    clock: Callable[[], float] = time.monotonic,
    sleep: Callable[[float], None] = time.sleep,
    *,
    spin_s: float = DEFAULT_SPIN_S,
    stats: RunStats | None = None,
    admit: Callable[[TickStart], bool] | None = None,
) -> RunStats:
    """Call `step(n, t_start)` every `period_s` on an absolute schedule and return its timing.

    Tick n is due at t0 + n·period (t0 = clock() at the call); `t_start` is the clock reading
    when the step starts. When the loop wakes up after later slots were due (a stall, or a step
    that overran), it runs the latest due slot and skips the ones before it: skipped slots never
    run, so a stall is never followed by a burst of late commands. `admit` sees each tick before
    it runs and ends the run by returning False (the lateness policy). `should_stop` is polled
    before each step (after the wait) and after it, so a stop takes effect at the end of the
    current tick. `duration_s` bounds the run to the slots due before t0 + duration (None =
    until stopped). Pass `stats` to accumulate into an existing `RunStats`, which then holds the
    rows even if `step` raises (the exception propagates; pair with `shutdown_guard`).
    """
    if not (math.isfinite(period_s) and period_s > 0.0):
        raise ValueError(f"period_s must be a positive duration, got {period_s}")
    stats = stats if stats is not None else RunStats(period_s=period_s)
    max_slots = _max_slots(duration_s, period_s)
    t0 = clock()
    n, previous_start = 0, None
    while (max_slots is None or n < max_slots) and not should_stop():
        first_due = t0 + n * period_s
        sleep_until(first_due, clock, sleep, spin_s)
        if should_stop():
            break
        start = clock()
        m = latest_due_slot(n, start, t0, period_s)
        if max_slots is not None and m >= max_slots:
            break  # held up past the run's end: nothing left to run
        due = t0 + m * period_s
        gap = 0.0 if previous_start is None else start - previous_start
        tick = TickStart(m, due, start, start - first_due, gap, m - n)
        if admit is not None and not admit(tick):
            break
        step(m, start)
        timing = TickTiming(tick.n, tick.due_s, tick.start_s, tick.late_s, tick.gap_s,
                            tick.skipped_before, clock())
        stats.add(timing)
        if on_tick_end is not None:
            on_tick_end(timing)
        n, previous_start = m + 1, start
    return stats


# --- Signals and shutdown ---------------------------------------------------------------------


class StopFlag:
    """A stop request set by a signal (or by hand); call it to poll, as `should_stop`."""

    def __init__(self) -> None:
        """Not set; no signal received."""
        self._event = threading.Event()
        self.signals: list[int] = []
        self.set_at_s: float | None = None  # time.monotonic() of the first request

    def __call__(self) -> bool:
        """Whether a stop was requested."""
        return self._event.is_set()

    def set(self, signum: int | None = None) -> None:
        """Request a stop (recording the signal number, if any)."""
        if signum is not None:
            self.signals.append(signum)
        if self.set_at_s is None:
            self.set_at_s = time.monotonic()
        self._event.set()


@contextmanager
def stop_on_signals(signals: Sequence[int] = STOP_SIGNALS) -> Iterator[StopFlag]:
    """Within the block, SIGINT/SIGTERM only set the yielded `StopFlag` (never raise).

    Every signal, a second Ctrl-C included, requests the same graceful stop at the end of the
    current tick, so no KeyboardInterrupt can cut a device write in half. The previous handlers
    are restored on exit (any exit path). A hung step can still be killed with SIGQUIT/SIGKILL;
    the stimulator then stops pulsing because commands stop (low-level mode). Must be entered
    from the main thread (Python only installs signal handlers there).
    """
    flag = StopFlag()
    previous = {}
    try:
        for s in signals:
            previous[s] = signal.signal(s, lambda signum, _frame: flag.set(signum))
        yield flag
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)


@dataclass(frozen=True)
class ShutdownRecord:
    """One shutdown callback's outcome: when it started after the exit began, how long it took,
    and the exception it raised (None if it succeeded)."""

    name: str
    started_after_s: float
    duration_s: float
    error: BaseException | None = None


@dataclass
class ShutdownReport:
    """What `shutdown_guard` did on exit (filled in when the block exits)."""

    records: list[ShutdownRecord] = field(default_factory=list)
    total_s: float = math.nan
    deferred_signals: list[int] = field(default_factory=list)

    @property
    def failures(self) -> list[ShutdownRecord]:
        """The callbacks that raised."""
        return [r for r in self.records if r.error is not None]


class ShutdownError(RuntimeError):
    """One or more shutdown callbacks raised after a block that itself exited normally."""

    def __init__(self, report: ShutdownReport) -> None:
        """Keep the report; the message names the failed callbacks."""
        names = ", ".join(f"{r.name}: {r.error!r}" for r in report.failures)
        super().__init__(f"shutdown callback(s) failed: {names}")
        self.report = report


ShutdownCallback = Callable[[], object] | tuple[str, Callable[[], object]]


def _named(cb: ShutdownCallback) -> tuple[str, Callable[[], object]]:
    """(name, callable) from a callable or a (name, callable) pair."""
    if isinstance(cb, tuple):
        return cb
    return getattr(cb, "__qualname__", repr(cb)), cb


def run_shutdown(
    callbacks: Sequence[ShutdownCallback], clock: Callable[[], float] = time.perf_counter
) -> ShutdownReport:
    """Run every callback in order, each protected (a raise does not skip the next), and time it.

    Exceptions of any kind (KeyboardInterrupt included) are caught and recorded, so the report
    always covers every callback; the caller decides what to re-raise.
    """
    report = ShutdownReport()
    begin = clock()
    for name, fn in map(_named, callbacks):
        start = clock()
        error: BaseException | None = None
        try:
            fn()
        except BaseException as exc:  # every callback must run, whatever the previous one did
            error = exc
            log.error("shutdown callback %s failed: %r", name, exc)
        report.records.append(ShutdownRecord(name, start - begin, clock() - start, error))
    report.total_s = clock() - begin
    return report


def _in_main_thread() -> bool:
    """Whether signal handlers can be installed from here."""
    return threading.current_thread() is threading.main_thread()


@contextmanager
def shutdown_guard(
    callbacks: Sequence[ShutdownCallback], *, shield_signals: bool = True
) -> Iterator[ShutdownReport]:
    """Run the shutdown `callbacks` in order on any exit from the block (normal, exception,
    signal), each protected and timed; put the stimulator's stop first (Ll_stop within 100 ms).

    While the callbacks run, SIGINT/SIGTERM are deferred (main thread only) and re-raised
    afterwards, so a Ctrl-C cannot interrupt the shutdown itself. If the block raised, that
    exception propagates (the callbacks' failures are logged and in the report); if it exited
    normally and a callback raised, `ShutdownError` is raised after all callbacks ran.
    """
    report = ShutdownReport()
    body_failed = False
    try:
        yield report
    except BaseException:
        body_failed = True
        raise
    finally:
        done = _shielded_shutdown(callbacks, report, shield_signals and _in_main_thread())
        for s in done.deferred_signals:
            signal.raise_signal(s)
        if done.failures and not body_failed:
            raise ShutdownError(done) from done.failures[0].error


def _shielded_shutdown(
    callbacks: Sequence[ShutdownCallback], report: ShutdownReport, shield: bool
) -> ShutdownReport:
    """`run_shutdown` into `report`, with stop signals deferred (recorded) while it runs."""
    previous = {}
    try:
        if shield:
            for s in STOP_SIGNALS:
                previous[s] = signal.signal(
                    s, lambda signum, _frame: report.deferred_signals.append(signum)
                )
        result = run_shutdown(callbacks)
        report.records.extend(result.records)
        report.total_s = result.total_s
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
    return report
