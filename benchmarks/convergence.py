"""The README's convergence table: the headline metrics of the bundled scenarios (whole run,
each behaviour, the comparison's ratios) at plant configurations from the old discrete default
to the converged reference, each against the reference.

    python benchmarks/convergence.py [--out FILE.json] [--scenarios NAME ...] [--duration S]
"""

import argparse
import json
import sys
import time

from hapc_drake.bench.accuracy import REFERENCE_PLANT, deviations, run_metrics
from hapc_drake.bench.suite import machine
from hapc_drake.config.scenario import PlantConfig, load_scenario

CONFIGURATIONS = {
    "continuous RK2 10 ms (default)": PlantConfig(),
    "continuous RK2 5 ms": PlantConfig(max_step_s=0.005),
    "continuous RK2 2 ms": PlantConfig(max_step_s=0.002),
    "continuous RK3 1e-5": PlantConfig(integrator="runge_kutta3", accuracy=1e-5,
                                       max_step_s=0.001),
    "SAP 10 ms (old default)": PlantConfig(time_step_s=0.01),
    "SAP 5 ms": PlantConfig(time_step_s=0.005),
    "SAP 2 ms": PlantConfig(time_step_s=0.002),
    "SAP 1 ms": PlantConfig(time_step_s=0.001),
    "SAP 0.5 ms": PlantConfig(time_step_s=0.0005),
}
SHORT_LIST = ("continuous RK2 10 ms (default)", "SAP 10 ms (old default)", "SAP 0.5 ms")


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", default=None, help="write the table as JSON here")
    parser.add_argument("--scenarios", nargs="+",
                        default=["high_low_error", "controller_comparison", "pilot_experiment"])
    parser.add_argument("--duration", type=float, default=None, help="shorten every run (s)")
    args = parser.parse_args(argv)
    result = {"machine": machine(), "reference": REFERENCE_PLANT.__dict__, "scenarios": {}}
    for name in args.scenarios:
        loaded = load_scenario(name)
        configs = CONFIGURATIONS if name == "high_low_error" else {
            k: CONFIGURATIONS[k] for k in SHORT_LIST}
        started = time.perf_counter()
        reference, ref_wall = run_metrics(loaded, REFERENCE_PLANT, args.duration)
        rows = {"reference": {"values": reference, "wall": ref_wall}}
        for label, plant in configs.items():
            values, wall = run_metrics(loaded, plant, args.duration)
            devs = deviations(values, reference)
            rows[label] = {"values": values, "wall": wall,
                           "relative": {d.name: d.relative for d in devs},
                           "all_ok": all(d.ok for d in devs),
                           "failing": [d.name for d in devs if not d.ok]}
            worst = max(devs, key=lambda d: abs(d.relative) if d.ok is False else 0.0)
            print(f"{name:22s} {label:32s} x{wall['simulated_s'] / wall['simulate_s']:6.1f} "
                  f"ok={rows[label]['all_ok']} worst failing: "
                  f"{worst.name if not worst.ok else '-'} {100 * worst.relative:+.1f}%",
                  flush=True)
        result["scenarios"][name] = rows
        print(f"{name}: {time.perf_counter() - started:.0f} s", flush=True)
    if args.out:
        with open(args.out, "w") as f:
            json.dump(result, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
