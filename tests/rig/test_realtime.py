"""Real-time conditions: when the whole process may be locked in memory (by hand), and a claim
that is released leaves the thread as it found it."""

import os
import resource

import pytest

from hapc_drake.rig.realtime import claim_realtime, may_lock_all

STATUS = "Name:\tpython\nCapPrm:\t{0}\nCapEff:\t{0}\nCapBnd:\t000001ffffffffff\n"


@pytest.mark.parametrize("cap_eff, limit, allowed", [
    ("000001fffeffffff", 8 * 2**20, True),   # root in a container: CAP_IPC_LOCK (bit 14) set
    ("0000000000004000", 8 * 2**20, True),   # that capability alone
    ("0000000000000000", 8 * 2**20, False),  # an ordinary user under the usual 8 MiB limit
    ("0000000000000000", resource.RLIM_INFINITY, True),  # limits.conf: memlock unlimited
    ("0000000000003fff", 8 * 2**20, False),  # every capability below it, not it
])
def test_memory_is_locked_only_where_the_limit_or_cap_ipc_lock_allows_the_whole_process(
        cap_eff, limit, allowed):
    assert may_lock_all(STATUS.format(cap_eff), limit) is allowed
    assert may_lock_all("", limit) is (limit == resource.RLIM_INFINITY)  # no status: the limit


def test_off_claims_nothing_and_a_released_claim_restores_the_thread():
    off = claim_realtime(False)
    assert off.report() == dict.fromkeys(("scheduling", "memory", "cpu"),
                                         "off (rig.realtime: false)")
    if not hasattr(os, "sched_setscheduler"):
        pytest.skip("no POSIX scheduling on this OS")
    policy, cpus = os.sched_getscheduler(0), os.sched_getaffinity(0)
    rt = claim_realtime(True)
    try:
        granted = rt.scheduling.startswith("SCHED_FIFO")
        assert granted == (os.sched_getscheduler(0) == os.SCHED_FIFO)
        assert rt.memory.startswith(("locked", "not locked"))
        if rt.cpu.startswith("CPU "):  # pinned to the last CPU
            assert os.sched_getaffinity(0) == {max(cpus)}
    finally:
        rt.release()
    assert os.sched_getscheduler(0) == policy and os.sched_getaffinity(0) == cpus
