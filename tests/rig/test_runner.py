"""Real-time runner: schedule, late and skipped ticks and stats on a fake clock; signals and
shutdown."""

import os
import signal
import threading
import time

import numpy as np
import pytest

from hapc_drake.rig import runner as R

P = 0.01
T0 = 1000.0


class FakeTime:
    """A clock that only moves when slept on or when a step 'computes' (`spend`)."""

    def __init__(self, oversleep=None, per_read_s: float = 0.0):
        self.t = T0
        self.sleeps: list[float] = []
        self.oversleep = list(oversleep) if oversleep is not None else []
        self.per_read_s = per_read_s

    def clock(self) -> float:
        self.t += self.per_read_s
        return self.t

    def sleep(self, dt: float) -> None:
        self.sleeps.append(dt)
        self.t += max(dt, 0.0) + (self.oversleep.pop(0) if self.oversleep else 0.0)

    def spend(self, dt: float) -> None:
        self.t += dt


def run_fake(durations, duration_s=None, fake=None, **kw):
    """Run on a fake clock where tick number k (in execution order) takes durations(k) s."""
    fake = fake or FakeTime()
    seen: list[tuple[int, float]] = []

    def step(n: int, t: float) -> None:
        seen.append((n, t))
        fake.spend(durations(len(seen) - 1))

    stats = R.run_realtime(step, P, duration_s, clock=fake.clock, sleep=fake.sleep,
                           spin_s=kw.pop("spin_s", 0.0), **kw)
    return stats, seen, fake


def test_absolute_schedule_does_not_drift():
    stats, seen, _ = run_fake(lambda k: 0.003, duration_s=10.0)
    assert stats.ticks == 1000 and [n for n, _ in seen] == list(range(1000))
    cols = stats.columns()
    np.testing.assert_array_equal(cols["due_s"], T0 + np.arange(1000) * P)
    assert np.all(np.abs(cols["late_s"]) < 1e-9)
    np.testing.assert_allclose(cols["latency_s"], 0.003, atol=1e-9)
    np.testing.assert_allclose(cols["gap_s"][1:], P, atol=1e-9)
    assert stats.late_ticks == 0 and stats.skipped_ticks == 0


def test_late_wakeups_do_not_accumulate():
    # Every sleep overshoots by 0.3 ms: a relative schedule (sleep(period) after each tick)
    # would drift by 0.3 s over 1000 ticks; the absolute one stays 0.3 ms late at worst.
    fake = FakeTime(oversleep=[3e-4] * 2000)
    stats, seen, _ = run_fake(lambda k: 0.002, duration_s=10.0, fake=fake)
    assert stats.ticks == 1000
    assert stats.late_max_s == pytest.approx(3e-4, abs=1e-9)
    assert stats.late_ticks == 0  # 0.3 ms is within LATE_AFTER_S
    assert seen[-1][1] == pytest.approx(T0 + 999 * P + 3e-4, abs=1e-9)


def test_slow_tick_skips_the_slots_it_overran_without_a_burst():
    # Tick 5 takes 25 ms: it ends at 75 ms, after slots 6 (60 ms) and 7 (70 ms) were due. Slot 6
    # is skipped, slot 7 runs at once (its work 15 ms later than slot 6's was due), then 8 on time.
    stats, seen, _ = run_fake(lambda k: 0.025 if k == 5 else 0.001, duration_s=0.2)
    ns = [n for n, _ in seen]
    assert ns == [0, 1, 2, 3, 4, 5, *range(7, 20)]
    assert stats.skipped_ticks == 1 and stats.late_ticks == 1
    assert stats.ticks + stats.skipped_ticks == 20
    starts = np.array([t for _, t in seen])
    assert starts[6] == pytest.approx(T0 + 0.075, abs=1e-9)
    assert starts[7] == pytest.approx(T0 + 0.08, abs=1e-9)
    assert np.all(np.diff(starts) >= 0.005 - 1e-9)  # no burst: never two ticks back to back
    row = stats.row(6)
    assert row.n == 7 and row.skipped_before == 1 and row.late
    assert row.late_s == pytest.approx(0.015) and row.gap_s == pytest.approx(0.025)
    assert stats.row(5).latency_s == pytest.approx(0.025)


@pytest.mark.parametrize("stall_ms, runs, skipped", [(5, 3, 0), (15, 4, 1), (25, 5, 2),
                                                     (60, 9, 6)])
def test_a_late_wakeup_runs_the_latest_due_slot(stall_ms, runs, skipped):
    # The wait before slot 3 overshoots by the stall (+ 0.5 ms, off the slots' due times): the
    # tick runs the latest slot whose due time has passed; the slots before it are skipped, and
    # the gap since tick 2 is the stall + a period.
    stall = stall_ms / 1e3 + 5e-4
    fake = FakeTime(oversleep=[0.0, 0.0, stall])
    stats, seen, _ = run_fake(lambda k: 0.001, duration_s=0.2, fake=fake)
    row = stats.row(3)
    assert row.n == runs and row.skipped_before == skipped
    assert row.late_s == pytest.approx(stall, abs=1e-9)
    assert row.gap_s == pytest.approx(P + stall, abs=1e-9)
    assert row.late


def test_admit_sees_each_tick_before_it_runs_and_can_end_the_run():
    seen_ticks: list[R.TickStart] = []

    def admit(tick: R.TickStart) -> bool:
        seen_ticks.append(tick)
        return tick.n < 4

    stats, seen, _ = run_fake(lambda k: 0.001, duration_s=1.0, admit=admit)
    assert [n for n, _ in seen] == [0, 1, 2, 3] and stats.ticks == 4
    assert [t.n for t in seen_ticks] == [0, 1, 2, 3, 4]  # tick 4 was refused: never ran


def test_deadline_edges():
    # Ending exactly at the next due time is on time; 0.5 ms later, slot 1 runs 0.5 ms late.
    stats, seen, _ = run_fake(lambda k: P if k == 0 else 0.001, duration_s=0.05)
    assert [n for n, _ in seen] == [0, 1, 2, 3, 4] and stats.late_ticks == 0
    stats, seen, _ = run_fake(lambda k: 0.0105 if k == 0 else 0.001, duration_s=0.05)
    assert [n for n, _ in seen] == [0, 1, 2, 3, 4] and stats.late_ticks == 0
    assert stats.row(1).late_s == pytest.approx(5e-4)
    # An overrun of the last slot: slots past the end are not "skipped".
    stats, seen, _ = run_fake(lambda k: 0.05 if k == 2 else 0.001, duration_s=0.03)
    assert stats.ticks == 3 and stats.skipped_ticks == 0


def test_latest_due_slot():
    assert R.latest_due_slot(4, T0 + 0.035, T0, P) == 4  # slot 4 not due yet: itself
    assert R.latest_due_slot(4, T0 + 0.040, T0, P) == 4
    assert R.latest_due_slot(4, T0 + 0.0499999, T0, P) == 4
    assert R.latest_due_slot(4, T0 + 5 * P, T0, P) == 5  # slot 5 due exactly now
    assert R.latest_due_slot(4, T0 + 0.1234, T0, P) == 12


def test_stats_on_known_latencies():
    # Tick k takes (k + 1) · 0.05 ms, k = 0 … 99: latencies 0.05 … 5 ms, all within the period.
    stats, _, _ = run_fake(lambda k: (k + 1) * 5e-5, duration_s=1.0)
    assert stats.ticks == 100 and stats.late_ticks == 0
    # NumPy's linear interpolation: p50 = 50.5 · 0.05 ms, p99 at rank 98.01 → 99.01 · 0.05 ms.
    assert stats.latency_p50_s == pytest.approx(50.5 * 5e-5, rel=1e-9)
    assert stats.latency_p99_s == pytest.approx(99.01 * 5e-5, rel=1e-9)
    assert stats.latency_max_s == pytest.approx(100 * 5e-5, rel=1e-9)
    assert stats.jitter_std_s == pytest.approx(0.0, abs=1e-9)
    summary = stats.summary()
    assert summary["ticks"] == 100 and summary["latency_max_s"] == stats.latency_max_s


def test_lateness_figures_on_known_lateness():
    late = [0.0, 1e-4, 2e-4, 3e-4] * 5  # the first sleep is before tick 1 (tick 0 is due at t0)
    stats, _, _ = run_fake(lambda k: 0.001, duration_s=0.2, fake=FakeTime(oversleep=late))
    lateness = np.array([0.0, *late[:19]])
    assert stats.jitter_std_s == pytest.approx(lateness.std(), abs=1e-9)
    assert stats.late_max_s == pytest.approx(3e-4, abs=1e-9)
    assert stats.late_p99_s == pytest.approx(np.percentile(lateness, 99), abs=1e-9)


def test_should_stop_on_tick_end_and_accumulated_stats():
    rows: list[R.TickTiming] = []
    stop_after = 7
    stats = R.RunStats(period_s=P)
    got, seen, _ = run_fake(lambda k: 0.001, should_stop=lambda: len(rows) >= stop_after,
                            on_tick_end=rows.append, stats=stats)
    assert got is stats and stats.ticks == stop_after and [r.n for r in rows] == list(range(7))
    assert list(stats.rows()) == rows


def test_exception_in_step_propagates_and_keeps_the_rows():
    stats = R.RunStats()

    def durations(k):
        if k == 4:
            raise RuntimeError("device write failed")
        return 0.001

    with pytest.raises(RuntimeError, match="device write failed"):
        run_fake(durations, stats=stats)
    assert stats.ticks == 4


def test_spin_wait_reaches_the_due_time():
    fake = FakeTime(per_read_s=1e-5)  # every clock read costs 10 µs
    stats, _, _ = run_fake(lambda k: 0.002, duration_s=0.1, fake=fake, spin_s=5e-4)
    late = stats.columns()["late_s"]
    assert stats.ticks == 10 and np.all(late >= 0) and np.all(late < 5e-5)
    assert all(dt == pytest.approx(P - 0.002 - 5e-4, abs=1e-4) for dt in fake.sleeps)


def test_short_real_clock_run_accounts_for_every_slot():
    """Robust on a busy machine: only the accounting and the wall duration are asserted."""
    t = time.monotonic()
    stats = R.run_realtime(lambda n, t: None, P, 0.3)
    elapsed = time.monotonic() - t
    assert stats.ticks + stats.skipped_ticks == 30 and stats.ticks >= 1
    assert 0.28 <= elapsed < 2.0
    assert np.all(stats.columns()["late_s"] >= 0.0)


# --- signals and shutdown -----------------------------------------------------------------------


def _callbacks(order: list[str]):
    def fes_stop():
        order.append("fes_stop")

    def broken():
        order.append("broken")
        raise OSError("port gone")

    def exo_safe_mode():
        order.append("exo_safe_mode")

    return [("fes.Ll_stop", fes_stop), broken, exo_safe_mode]


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_signal_from_outside_stops_gracefully_and_shuts_down(signum):
    before = signal.getsignal(signum)
    order: list[str] = []
    ticks: list[int] = []
    timer = threading.Timer(0.05, os.kill, (os.getpid(), signum))
    with (
        pytest.raises(R.ShutdownError, match="port gone") as info,
        R.shutdown_guard(_callbacks(order)) as report,
        R.stop_on_signals() as stop,
    ):
        timer.start()
        stats = R.run_realtime(lambda n, t: ticks.append(n), P, 10.0, should_stop=stop)
    timer.join()
    assert stop() and stop.signals == [signum]
    assert 1 <= stats.ticks < 100  # stopped long before the 10 s
    assert order == ["fes_stop", "broken", "exo_safe_mode"]
    assert [r.name for r in report.records][0] == "fes.Ll_stop"
    assert report.records[0].started_after_s < 0.1 and report.records[0].error is None
    assert isinstance(info.value.report.failures[0].error, OSError)
    assert signal.getsignal(signum) is before


def test_double_sigint_inside_a_step_never_interrupts_it():
    order: list[str] = []
    finished: list[int] = []

    def step(n: int, t: float) -> None:
        if n == 5:
            os.kill(os.getpid(), signal.SIGINT)
            os.kill(os.getpid(), signal.SIGINT)  # a second Ctrl-C: still graceful
            time.sleep(0.001)  # the handlers run here, mid-"device write"
        finished.append(n)

    with (
        pytest.raises(R.ShutdownError),
        R.shutdown_guard(_callbacks(order)),
        R.stop_on_signals() as stop,
    ):
        stats = R.run_realtime(step, P, 10.0, should_stop=stop)
    # slot 5 completed, then the run stopped (a machine stall may have skipped earlier slots:
    # executed and skipped slots are 0–5 either way)
    assert finished[-1] == 5 and stats.ticks == len(finished)
    assert stats.ticks + stats.skipped_ticks == 6
    assert stop.signals == [signal.SIGINT, signal.SIGINT]
    assert order == ["fes_stop", "broken", "exo_safe_mode"]
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_shutdown_runs_on_exception_and_keyboard_interrupt():
    for exc in (ValueError("controller bug"), KeyboardInterrupt()):
        order: list[str] = []
        with pytest.raises(type(exc)), R.shutdown_guard(_callbacks(order)) as report:
            raise exc
        assert order == ["fes_stop", "broken", "exo_safe_mode"]
        assert len(report.failures) == 1 and report.total_s >= 0.0
    order = []
    with R.shutdown_guard(_callbacks(order)[::2]) as report:
        pass
    assert order == ["fes_stop", "exo_safe_mode"] and not report.failures


def test_ctrl_c_during_shutdown_is_deferred_until_every_callback_ran():
    order: list[str] = []

    def first():
        os.kill(os.getpid(), signal.SIGINT)  # default handler: would raise KeyboardInterrupt here
        time.sleep(0.001)
        order.append("first done")

    with (
        pytest.raises(KeyboardInterrupt),
        R.shutdown_guard([first, lambda: order.append("2")]) as rep,
    ):
        pass
    assert order == ["first done", "2"] and rep.deferred_signals == [signal.SIGINT]
    assert not rep.failures
