"""Where the loop's time went between two ticks, read from Linux's counters at each tick's start:
the loop thread's own CPU time, its wait for a CPU while runnable (its run queue), the CPU time
of the process's other threads (the emulated devices, the live view, which hold the interpreter
while they run), the hypervisor's steal on the loop's CPUs and the loop's major page faults
(memory paged out and read back). So a late tick can be explained (ticks.csv's `late_cause`),
not only counted. Plain Python, no Drake; about 15 µs a tick.

Where a counter is missing (no /proc: not Linux) its share is NaN and the cause is judged
without it.
"""

from __future__ import annotations

import math
import os
import time

try:
    import resource
except ImportError:  # not POSIX
    resource = None
from dataclasses import dataclass

SCHEDSTAT = "/proc/thread-self/schedstat"  # ns on a CPU, ns waiting on a run queue, slices
PROC_STAT = "/proc/stat"  # per-CPU jiffies: user nice system idle iowait irq softirq steal
STEAL_FIELD = 8  # of a "cpuN" line, after the name
STAT_BYTES = 4096  # enough for the "cpu" lines of a small machine; the rest is cut
TICKS_PER_S = os.sysconf("SC_CLK_TCK") if hasattr(os, "sysconf") else 100


@dataclass(frozen=True)
class TickShare:
    """The shares of one interval (s): the loop's own CPU, its run-queue wait, the other
    threads' CPU and the hypervisor's steal (at the jiffy's resolution, 10 ms), and the loop's
    major page faults (a count); NaN where unknown."""

    own_cpu_s: float
    runqueue_s: float
    threads_s: float
    steal_s: float
    major_faults: float = math.nan


UNKNOWN = TickShare(math.nan, math.nan, math.nan, math.nan)
_RUSAGE_THREAD = getattr(resource, "RUSAGE_THREAD", None)


def _open(path: str) -> int | None:
    """A read-only descriptor of `path`, or None where it does not exist (not Linux)."""
    try:
        return os.open(path, os.O_RDONLY)
    except OSError:
        return None


class TickProbe:
    """Samples the counters; `share()` gives what changed since the previous call. Open and
    call it from the loop's own thread (the run-queue counter is that thread's)."""

    def __init__(self) -> None:
        self._schedstat = _open(SCHEDSTAT)
        self._stat = _open(PROC_STAT)
        cpus = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else []
        self._cpu_lines = {f"cpu{c}".encode() for c in cpus}
        self._last = self._sample()

    def _runqueue_ns(self) -> float:
        if self._schedstat is None:
            return math.nan
        return float(os.pread(self._schedstat, 64, 0).split()[1])

    def _steal_ticks(self) -> tuple[int, ...] | None:
        """Steal jiffies per CPU the loop may run on (the worst of them stalls it)."""
        if self._stat is None:
            return None
        lines = os.pread(self._stat, STAT_BYTES, 0).split(b"\n")
        return tuple(int(f[STEAL_FIELD]) for f in map(bytes.split, lines)
                     if f and f[0] in self._cpu_lines and len(f) > STEAL_FIELD)

    def _sample(self) -> tuple:
        faults = (math.nan if _RUSAGE_THREAD is None
                  else float(resource.getrusage(_RUSAGE_THREAD).ru_majflt))
        return (time.thread_time(), self._runqueue_ns(), time.process_time(),
                self._steal_ticks(), faults)

    def share(self) -> TickShare:
        """The shares since the previous call (or since the probe was made)."""
        now = self._sample()
        own0, rq0, proc0, steal0, faults0 = self._last
        own1, rq1, proc1, steal1, faults1 = now
        self._last = now
        own = own1 - own0
        steal = math.nan
        if steal0 is not None and steal1 is not None and len(steal0) == len(steal1) and steal0:
            steal = max(b - a for a, b in zip(steal0, steal1, strict=True)) / TICKS_PER_S
        return TickShare(own, (rq1 - rq0) / 1e9, max(0.0, (proc1 - proc0) - own), steal,
                         faults1 - faults0)

    def close(self) -> None:
        """Close the counters' files."""
        for fd in (self._schedstat, self._stat):
            if fd is not None:
                os.close(fd)
        self._schedstat = self._stat = None
