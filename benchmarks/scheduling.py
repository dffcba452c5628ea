"""Can this machine hold 100 Hz at all? A trivial loop on the rig runner's schedule (coarse
sleep, then a 0.5 ms spin), no Drake, no devices: every tick more than 5 ms late is the
machine's own (the operating system's or the hypervisor's), not the rig's. Each late tick is
given its cause as a session gives it (`hapc_drake.rig.tick_probe`: the hypervisor's steal, the
run queue, ...), and the longest interval between two ticks is set against the Exo-H3 link's
30 ms. Run it beside a `hapc rig` session that stopped on a late tick to tell the two apart.

    python benchmarks/scheduling.py [SECONDS]        (default 30)
"""

import sys
from collections import Counter

from hapc_drake.rig.lateness import LATE_CAUSES, late_cause
from hapc_drake.rig.runner import TickStart, run_realtime
from hapc_drake.rig.tick_probe import TickProbe

PERIOD_S = 0.01
EXO_LINK_S = 0.030  # the bundled rig.exo.stale_after_s
STALL_APART_S = 0.015  # late ticks closer than this are one stall


def main(seconds: float) -> int:
    """Print the late ticks (as the session counts them) with their causes; exit 1 if there
    were any."""
    probe = TickProbe()
    late, causes = [], Counter()

    def admit(tick: TickStart) -> bool:
        share = probe.share()
        cause = late_cause(tick, share, PERIOD_S)
        if cause is not None:
            causes[cause] += 1
            late.append((tick.due_s, tick.late_s, cause, share.steal_s))
        return True

    stats = run_realtime(lambda n, t: None, PERIOD_S, seconds, admit=admit)
    probe.close()
    longest = max(stats.gap_s, default=0.0)
    t0 = stats.due_s[0] if stats.ticks else 0.0  # the first slot's due time: session time 0
    stalls = [row for i, row in enumerate(late)
              if i == 0 or row[0] - late[i - 1][0] > STALL_APART_S]
    by_cause = ", ".join(f"{c} {causes[c]}" for c in LATE_CAUSES if causes[c]) or "none"
    print(f"{stats.ticks} ticks at 100 Hz ({stats.skipped_ticks} slots skipped): {len(late)} "
          f"late, in {len(stalls)} stall(s); by cause: {by_cause}; longest interval between "
          f"ticks {1e3 * longest:.1f} ms (the Exo-H3 link allows {1e3 * EXO_LINK_S:g})")
    for t, d, c, steal in stalls:
        print(f"  at {t - t0:.2f} s: {1e3 * d:.1f} ms late ({c}, steal {1e3 * steal:.0f} ms)")
    return 1 if late else 0


if __name__ == "__main__":
    sys.exit(main(float(sys.argv[1]) if len(sys.argv) > 1 else 30.0))
