"""Benchmark: wall time of the 64-cycle high/low-error HAPC scenario (simulation only: building
the diagram, loading compiled kernels and writing results are timed separately).

    python benchmarks/bench_simulation.py [--repeats 5] [--scenario high_low_error]

Prints the median and every run, and the machine it ran on.
"""

import argparse
import json
import os
import platform
import statistics
import time

from hapc_drake.scenario import load_scenario
from hapc_drake.simulate import simulate


def machine() -> dict:
    """What the figures were measured on."""
    cpu = platform.processor() or "unknown"
    try:
        with open("/proc/cpuinfo") as info:
            names = [ln.split(":", 1)[1].strip() for ln in info if ln.startswith("model name")]
        cpu = names[0] if names else cpu
    except OSError:
        pass
    return {"cpu": cpu, "cores": os.cpu_count(), "python": platform.python_version(),
            "platform": platform.platform()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--scenario", default="high_low_error")
    args = parser.parse_args()
    loaded = load_scenario(args.scenario)
    runs = []
    for i in range(args.repeats):
        started = time.perf_counter()
        log = simulate(loaded)
        total = time.perf_counter() - started
        runs.append(log.wall_s | {"total": total})
        print(f"run {i + 1}: simulate {log.wall_s['simulate']:.3f} s for "
              f"{log.wall_s['simulated']:.1f} s simulated (startup {log.wall_s['build']:.2f} s)")
    median = statistics.median(r["simulate"] for r in runs)
    simulated = runs[0]["simulated"]
    result = {"machine": machine(), "scenario": args.scenario,
              "simulated_s": round(simulated, 2), "simulate_wall_s_median": round(median, 3),
              "realtime_factor_median": round(simulated / median, 1),
              "startup_s_median": round(statistics.median(r["build"] for r in runs), 3)}
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
