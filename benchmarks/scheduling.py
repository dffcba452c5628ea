"""Can this machine hold 100 Hz at all? A trivial loop on the rig runner's schedule (coarse
sleep, then a 0.5 ms spin), no Drake, no devices: every tick more than 5 ms late is the
machine's own (the operating system's or the hypervisor's), not the rig's. Run it beside a
`hapc rig` session that missed deadlines to tell the two apart.

    python benchmarks/scheduling.py [SECONDS]        (default 30)
"""

import sys
import time

PERIOD_S = 0.01
LATE_S = 0.005


def main(seconds: float) -> int:
    """Print the ticks that started more than 5 ms late; exit 1 if there were any."""
    t0 = time.monotonic()
    late = []
    for n in range(int(seconds / PERIOD_S)):
        due = t0 + n * PERIOD_S
        while time.monotonic() < due - 0.0005:
            time.sleep(0.0002)
        while time.monotonic() < due:
            pass
        lateness = time.monotonic() - due
        if lateness > LATE_S:
            late.append((n * PERIOD_S, lateness))
    stalls = [(t, d) for i, (t, d) in enumerate(late) if i == 0 or t - late[i - 1][0] > 0.015]
    print(f"{int(seconds / PERIOD_S)} ticks at 100 Hz: {len(late)} started more than 5 ms late, "
          f"in {len(stalls)} stall(s)" + "".join(f"\n  at {t:.2f} s: {1e3 * d:.1f} ms"
                                              for t, d in stalls))
    return 1 if late else 0


if __name__ == "__main__":
    sys.exit(main(float(sys.argv[1]) if len(sys.argv) > 1 else 30.0))
