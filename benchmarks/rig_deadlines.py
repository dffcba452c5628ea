"""Whose late tick was it? Runs `hapc rig SCENARIO --duration S` several times beside
canaries (one process pinned to each CPU, each a sleep-only 1 kHz loop: no Drake, no devices,
a few % of a CPU) and matches every late tick of a session to the canaries' stalls on the
shared monotonic clock. (With `rig.realtime` the loop runs at SCHED_FIFO on the last CPU, where
a stall of the loop itself also holds that CPU's canary up: only the other canaries' stalls are
then evidence of the machine's.) A miss that overlaps a canary's
stall is the machine's (the hypervisor paused a virtual CPU, or the OS did not run a sleeping
process for more than 3 ms); a miss while every canary was on time is the rig's own. Virtual
CPUs stall one at a time too, so a single canary on an unpinned CPU misses some of the
machine's stalls.

    python benchmarks/rig_deadlines.py [--runs N] [--duration S] [--scenario NAME] [--out DIR]

Exit 1 if any late tick is the rig's own.
"""

import argparse
import csv
import json
import os
import subprocess
import sys
import time
from pathlib import Path

CANARY_PERIOD_S = 0.001  # fine enough that every CPU stall of 4 ms or more wakes a canary late
CANARY_LATE_S = 0.003
MARGIN_S = 0.002  # clock reads on either side of a stall
LATE_AFTER_S = 0.005  # hapc_drake.rig.runner's: a tick whose work starts later than this is late


def canary(cpu: int, seconds: float, out: Path) -> None:
    """On CPU `cpu` only, sleep to every 1 ms slot; keep `out` up to date with the slots that
    woke more than 3 ms late, as [due_monotonic_s, lateness_s] pairs (it is killed, not
    asked to stop)."""
    os.sched_setaffinity(0, {cpu})
    t0 = time.monotonic()
    late: list[list[float]] = []
    out.write_text(json.dumps({"t0": t0, "late": late}))  # rewritten at every stall
    for n in range(int(seconds / CANARY_PERIOD_S)):
        due = t0 + n * CANARY_PERIOD_S
        wait = due - time.monotonic()
        if wait > 0:
            time.sleep(wait)
        lateness = time.monotonic() - due
        if lateness > CANARY_LATE_S:
            late.append([due, lateness])
            out.write_text(json.dumps({"t0": t0, "late": late}))


def session_misses(folder: Path) -> tuple[dict, list[tuple[float, float]]]:
    """The session's rig summary and its late ticks as (due, start) monotonic intervals: from
    the due time of the first slot the tick's work was for to when it started."""
    rig = json.loads((folder / "summary.json").read_text())["rig"]
    t0, period = rig["t0_monotonic_s"], 1.0 / rig["timing"]["rate_hz"]
    misses = []
    last = None
    with open(folder / "ticks.csv", newline="") as f:
        for row in csv.DictReader(f):
            late_s, skipped = 1e-3 * float(row["late_ms"]), int(row["skipped_before"])
            if skipped > 0 or late_s > LATE_AFTER_S:
                due = t0 + (int(row["tick"]) - skipped) * period
                misses.append((due, due + late_s))
            last = row
    if rig.get("lateness", {}).get("refused") and last is not None:
        # the tick the policy refused never ran: from the last tick's start, the longest gap
        start = t0 + int(last["tick"]) * period + 1e-3 * float(last["late_ms"])
        misses.append((start, start + 1e-3 * rig["lateness"]["exo_link"]["worst_ms"]))
    return rig, misses


def machine_stall_ms(miss: tuple[float, float], stalls: list[list[float]]) -> float | None:
    """The largest lateness (ms) of a canary slot whose stall meets the late tick's interval,
    or None if every canary was on time then."""
    start, end = miss
    met = [lat for d, lat in stalls if d - MARGIN_S <= end and start <= d + lat + MARGIN_S]
    return round(1e3 * max(met), 1) if met else None


def stall_count(stalls: list[list[float]]) -> int:
    """Distinct stalls among the canaries' late slots (slots of one stall overlap in time)."""
    ends = sorted((d, d + lat) for d, lat in stalls)
    count, reach = 0, -1.0
    for start, end in ends:
        if start > reach + CANARY_PERIOD_S:
            count += 1
        reach = max(reach, end)
    return count


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=5, help="sessions to run (default 5)")
    ap.add_argument("--duration", type=float, default=30.0, help="seconds each (default 30)")
    ap.add_argument("--scenario", default="rig_emulated",
                    help="rig scenario (default rig_emulated)")
    ap.add_argument("--out", type=Path, default=Path("results/rig_deadlines"),
                    help="folder for the sessions and the report (default results/rig_deadlines)")
    args = ap.parse_args()
    if args.runs < 1 or not args.duration > 0:
        ap.error("--runs must be ≥ 1 and --duration > 0")
    args.out.mkdir(parents=True, exist_ok=True)
    runs = []
    for i in range(args.runs):
        folder = args.out / f"session_{i + 1}"
        cpus = sorted(os.sched_getaffinity(0))
        canary_files = [args.out / f"canary_{i + 1}_cpu{c}.json" for c in cpus]
        # The canaries outlive the session's start-up (device opening, warm-up) and its end.
        watch = [subprocess.Popen([sys.executable, __file__, "--canary", str(c),
                                   str(args.duration + 60), str(f)])
                 for c, f in zip(cpus, canary_files, strict=True)]
        rc = subprocess.call([sys.executable, "-m", "hapc_drake.cli", "rig", args.scenario,
                              "--duration", str(args.duration), "--out", str(folder), "--force",
                              "--quiet", "--no-view"])
        for w in watch:
            w.terminate()
            w.wait()
        if rc not in (0, 3, 4) or not (folder / "summary.json").exists():  # 4: a fault
            print(f"run {i + 1}: hapc rig exited {rc} without a summary", file=sys.stderr)
            return 2
        stalls = ([s for f in canary_files for s in json.loads(f.read_text())["late"]]
                  if all(f.exists() for f in canary_files) else None)
        rig, misses = session_misses(folder)
        during = [machine_stall_ms(m, stalls) for m in misses] if stalls is not None else None
        machine = None if during is None else sum(d is not None for d in during)
        runs.append({"session": str(folder), "ended": rig["ended"], "ticks": rig["timing"]["ticks"],
                     "late_ticks": len(misses), "machine_stalls": stall_count(stalls or []),
                     "misses_during_machine_stall": machine,
                     "misses_rig_own": None if machine is None else len(misses) - machine,
                     "misses": [{"time_s": round(a - rig["t0_monotonic_s"], 3),
                                 "late_ms": round(1e3 * (b - a), 1),
                                 "canary_late_ms": None if during is None else during[j]}
                                for j, (a, b) in enumerate(misses)],
                     "latency_p99_ms": rig["timing"]["latency_p99_ms"],
                     "latency_max_ms": rig["timing"]["latency_max_ms"]})
        r = runs[-1]
        print(f"run {i + 1}: {r['ticks']} ticks, {r['late_ticks']} late "
              f"({r['misses_during_machine_stall']} during a machine stall), "
              f"machine stalls {r['machine_stalls']}, latency p99 {r['latency_p99_ms']} ms, "
              f"max {r['latency_max_ms']} ms; {r['ended']}", flush=True)
    (args.out / "report.json").write_text(json.dumps(runs, indent=1))
    own = sum(r["misses_rig_own"] or 0 for r in runs)
    clean = sum(r["late_ticks"] == 0 for r in runs)
    print(f"{clean} of {len(runs)} sessions without a late tick; "
          f"late ticks not explained by a machine stall: {own}")
    return 1 if own else 0


if __name__ == "__main__":
    if len(sys.argv) == 5 and sys.argv[1] == "--canary":
        canary(int(sys.argv[2]), float(sys.argv[3]), Path(sys.argv[4]))
        sys.exit(0)
    sys.exit(main())
