"""Real-time conditions for the rig loop where the OS allows them: FIFO scheduling, memory
locked, a CPU of its own; each one that cannot be had is said, with why, and the loop runs
without it. Linux only (elsewhere every item reports "not available on this OS").

`claim_realtime` applies to the calling thread (the loop's): the emulators' and the live view's
threads keep the ordinary policy and may use the other CPUs. `release` puts everything back."""

from __future__ import annotations

import ctypes
import ctypes.util
import os
import resource
from dataclasses import dataclass, field
from pathlib import Path

FIFO_PRIORITY = 50  # the middle of Linux's 1–99: above every ordinary process, below the kernel's
EMULATED_DEVICE_PRIORITY = 40  # an emulated device's thread: above ordinary work, below the loop
_MCL_CURRENT, _MCL_FUTURE = 1, 2


@dataclass
class Realtime:
    """What the loop got: each item's outcome in words, and how to undo them."""

    scheduling: str = "not requested"
    memory: str = "not requested"
    cpu: str = "not requested"
    _policy: tuple[int, int] | None = field(default=None, repr=False)
    _affinity: set[int] | None = field(default=None, repr=False)
    _locked: bool = field(default=False, repr=False)

    def report(self) -> dict:
        """The outcomes, JSON-ready."""
        return {"scheduling": self.scheduling, "memory": self.memory, "cpu": self.cpu}

    def release(self) -> None:
        """Back to the ordinary policy, memory unlocked, every CPU."""
        if self._policy is not None:
            policy, priority = self._policy
            _try(lambda: os.sched_setscheduler(0, policy, os.sched_param(priority)))
        if self._affinity is not None:
            _try(lambda: os.sched_setaffinity(0, self._affinity))
        if self._locked:
            libc = _libc()
            if libc is not None:
                libc.munlockall()
        self._policy = self._affinity = None
        self._locked = False


def _try(action) -> str | None:
    """Run `action`; the OS's reason as text if it refused, else None."""
    try:
        action()
    except (OSError, AttributeError, ValueError) as err:
        return getattr(err, "strerror", None) or str(err)
    return None


def _libc():
    name = ctypes.util.find_library("c")
    return ctypes.CDLL(name, use_errno=True) if name else None


def claim_realtime(enabled: bool = True) -> Realtime:
    """Ask for FIFO scheduling, locked memory and a CPU of its own for the calling thread."""
    rt = Realtime()
    if not enabled:
        rt.scheduling = rt.memory = rt.cpu = "off (rig.realtime: false)"
        return rt
    if not hasattr(os, "sched_setscheduler"):
        rt.scheduling = rt.memory = rt.cpu = "not available on this OS"
        return rt
    previous = (os.sched_getscheduler(0), os.sched_getparam(0).sched_priority)
    why = _try(lambda: os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(FIFO_PRIORITY)))
    if why is None:
        rt._policy = previous
        rt.scheduling = f"SCHED_FIFO priority {FIFO_PRIORITY}"
    else:
        rt.scheduling = (f"ordinary (SCHED_FIFO refused: {why}; grant CAP_SYS_NICE or an "
                         "rtprio limit in /etc/security/limits.conf)")
    rt.memory = _lock_memory(rt)
    cpus = sorted(os.sched_getaffinity(0))
    if len(cpus) < 2:
        rt.cpu = f"shared (only CPU {cpus[0]} is available to this process)"
    else:
        mine = cpus[-1]  # the last: the OS puts interrupts and new work on the first ones
        why = _try(lambda: os.sched_setaffinity(0, {mine}))
        if why is None:
            rt._affinity = set(cpus)
            rt.cpu = f"CPU {mine} (of {len(cpus)}; other processes may still use it)"
        else:
            rt.cpu = f"any (pinning refused: {why})"
    return rt


def hold_fifo(priority: int) -> str:
    """SCHED_FIFO at `priority` for the calling thread (an emulated device's), where allowed;
    what happened, in words."""
    if not hasattr(os, "sched_setscheduler"):
        return "not available on this OS"
    why = _try(lambda: os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority)))
    return f"SCHED_FIFO priority {priority}" if why is None else f"ordinary ({why})"


CAP_IPC_LOCK = 14  # Linux's capability to lock memory beyond RLIMIT_MEMLOCK (capability.h)


def may_lock_all(status: str, memlock_soft: int) -> bool:
    """Whether mlockall of the whole process can succeed: the memory-lock limit is unlimited,
    or the process holds CAP_IPC_LOCK (bit 14 of `CapEff` in /proc/self/status's text
    `status`), which Linux exempts from the limit. (Locking under a finite limit would make
    every later allocation past it fail.)"""
    if memlock_soft == resource.RLIM_INFINITY:
        return True
    for line in status.splitlines():
        if line.startswith("CapEff:"):
            return bool(int(line.split()[1], 16) >> CAP_IPC_LOCK & 1)
    return False


def _lock_memory(rt: Realtime) -> str:
    """mlockall where the memory-lock limit (or CAP_IPC_LOCK) allows the whole process; why
    not, otherwise. Locked, the loop's memory is never paged out (a page read back from the
    disk in a tick would make it late: `paging`)."""
    soft, _ = resource.getrlimit(resource.RLIMIT_MEMLOCK)
    try:
        status = Path("/proc/self/status").read_text()
    except OSError:
        status = ""
    if not may_lock_all(status, soft):
        return (f"not locked (the memory-lock limit is {soft // 2**20} MiB, less than the "
                "process; raise memlock in /etc/security/limits.conf or grant CAP_IPC_LOCK)")
    libc = _libc()
    if libc is None:
        return "not locked (no C library found)"
    if libc.mlockall(_MCL_CURRENT | _MCL_FUTURE) != 0:
        return f"not locked ({os.strerror(ctypes.get_errno())})"
    rt._locked = True
    return "locked (mlockall)"
