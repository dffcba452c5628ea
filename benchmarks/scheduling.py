"""Can this machine hold 100 Hz at all? A trivial loop on the rig runner's schedule (coarse
sleep, then a 0.5 ms spin), no Drake, no devices: every tick more than 5 ms late is the
machine's own (the operating system's or the hypervisor's), not the rig's. Each late tick is
given its cause as a session gives it (`hapc_drake.rig.tick_probe`: the hypervisor's steal, the
run queue, ...), and the longest interval between two ticks is set against the Exo-H3 link's
30 ms. Run it beside a `hapc rig` session that stopped on a late tick to tell the two apart.

    python benchmarks/scheduling.py [SECONDS]        (default 30)
"""

import sys
import time
from collections import Counter

from hapc_drake.rig.lateness import LATE_CAUSES, late_cause
from hapc_drake.rig.runner import LATE_AFTER_S, TickStart, sleep_until
from hapc_drake.rig.tick_probe import TickProbe

PERIOD_S = 0.01
EXO_LINK_S = 0.030  # the bundled rig.exo.stale_after_s
STALL_APART_S = 0.015  # late ticks closer than this are one stall


def main(seconds: float) -> int:
    """Print the ticks that started more than 5 ms late with their causes; exit 1 if there
    were any."""
    probe = TickProbe()
    t0 = time.monotonic()
    late, causes, longest, previous = [], Counter(), 0.0, None
    for n in range(int(seconds / PERIOD_S)):
        due = t0 + n * PERIOD_S
        sleep_until(due)
        start = time.monotonic()
        gap = 0.0 if previous is None else start - previous
        previous, longest = start, max(longest, gap)
        share = probe.share()
        tick = TickStart(n, due, start, start - due, gap, 0)
        if tick.late_s > LATE_AFTER_S:
            cause = late_cause(tick, share, PERIOD_S)
            causes[cause] += 1
            late.append((n * PERIOD_S, tick.late_s, cause, share.steal_s))
    probe.close()
    stalls = [row for i, row in enumerate(late)
              if i == 0 or row[0] - late[i - 1][0] > STALL_APART_S]
    print(f"{int(seconds / PERIOD_S)} ticks at 100 Hz: {len(late)} started more than "
          f"{1e3 * LATE_AFTER_S:g} ms late, in {len(stalls)} stall(s); by cause: "
          + (", ".join(f"{c} {causes[c]}" for c in LATE_CAUSES if causes[c]) or "none")
          + f"; longest interval between ticks {1e3 * longest:.1f} ms (the Exo-H3 link allows "
          f"{1e3 * EXO_LINK_S:g})"
          + "".join(f"\n  at {t:.2f} s: {1e3 * d:.1f} ms late ({c}, steal {1e3 * s:.0f} ms)"
                    for t, d, c, s in stalls))
    return 1 if late else 0


if __name__ == "__main__":
    sys.exit(main(float(sys.argv[1]) if len(sys.argv) > 1 else 30.0))
