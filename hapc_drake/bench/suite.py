"""`hapc bench`: the speed cases — the 64-cycle HAPC scenario, a 10-minute pilot run, the
controller's cost per 100 Hz tick, the parallel comparison, sweeps, and the OpenSim peer — each
simulation case read against the machine's floor measured beside it, and with its headline
metrics' deviation from the converged reference plant."""

import dataclasses
import os
import platform
import statistics
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from hapc_drake.config.scenario import LoadedScenario, load_scenario

# Reading speed against the machine: the floor measured beside each run, and the ×
# real time a run's cost in floors gives at this machine's quiet floor (README: Performance).
FLOOR_TICKS_PER_RUN = 1000
NOMINAL_FLOOR_US = 25.0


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


def case_scenario(name: str, loaded: LoadedScenario, repeats: int,
                  duration_s: float | None = None, reference: bool = True) -> dict:
    """Median wall time of the simulation alone (start-up excluded) over `repeats` runs, and
    the headline metrics' deviation from the same run with the converged reference plant
    (hapc_drake.bench.accuracy)."""
    from hapc_drake.sim.simulate import simulate

    runs, floors = [], []
    for _ in range(repeats):  # the floor just before and after each run: the machine then
        before = case_floor(FLOOR_TICKS_PER_RUN)["per_tick_us"]
        runs.append(simulate(loaded, duration_s=duration_s))
        floors.append(0.5 * (before + case_floor(FLOOR_TICKS_PER_RUN)["per_tick_us"]))
    walls = [r.wall_s["simulate"] for r in runs]
    simulated = runs[0].wall_s["simulated"]
    ticks = simulated * loaded.scenario.controller.rate_hz
    in_floors = statistics.median(w / ticks * 1e6 / f for w, f in zip(walls, floors,
                                                                         strict=True))
    case = {"name": name, "wall_s_median": statistics.median(walls), "wall_s_runs": walls,
            "simulated_s": simulated, "realtime_factor": simulated / statistics.median(walls),
            "startup_s": statistics.median(r.wall_s["build"] for r in runs),
            "floor_us_runs": floors, "per_tick_floors": in_floors,
            "realtime_factor_at_nominal_floor": 1e6 / (in_floors * NOMINAL_FLOOR_US *
                                                       loaded.scenario.controller.rate_hz)}
    if reference:
        case["accuracy_vs_reference"] = accuracy_vs_reference(loaded, runs[0], duration_s)
    return case


def accuracy_vs_reference(loaded: LoadedScenario, log, duration_s: float | None) -> dict:
    """Every headline metric of `log` (a run of `loaded`) against the reference plant's run."""
    from hapc_drake.bench.accuracy import (
        REFERENCE_PLANT,
        TOLERANCE,
        deviations,
        headline_metrics,
        with_plant,
    )
    from hapc_drake.results.tables import align, summary
    from hapc_drake.sim.simulate import simulate

    def metrics(case: LoadedScenario, run) -> dict[str, float]:
        return headline_metrics(summary(align(run, len(case.scenario.channels)), case,
                                        run.wall_s))

    reference = with_plant(loaded, REFERENCE_PLANT)
    devs = deviations(metrics(loaded, log),
                      metrics(reference, simulate(reference, duration_s=duration_s)))
    worst = max(devs, key=lambda d: abs(d.relative) if not d.ok else
                min(abs(d.relative), TOLERANCE))
    return {"reference_plant": dataclasses.asdict(REFERENCE_PLANT), "tolerance": TOLERANCE,
            "all_within": all(d.ok for d in devs), "metrics": len(devs),
            "worst": {"name": worst.name, "relative": worst.relative},
            "deviations": {d.name: {"value": d.value, "reference": d.reference,
                                    "relative": d.relative, "within": d.ok} for d in devs}}


def case_controller_tick(loaded: LoadedScenario, seconds: float) -> dict:
    """The controller Diagram alone, fed recorded joint angles and their rates (zero-order-hold
    trajectory sources, C++) at 100 Hz: wall time per tick, median over blocks of 100 ticks."""
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import TrajectorySource
    from pydrake.trajectories import PiecewisePolynomial

    from hapc_drake.controller import make_controller
    from hapc_drake.results.tables import align
    from hapc_drake.sim.simulate import simulate

    recorded = align(simulate(loaded, duration_s=seconds), len(loaded.scenario.channels))
    builder = DiagramBuilder()
    controller = builder.AddSystem(make_controller(loaded))
    t_rec = recorded.time - recorded.time[0]
    for name, values in (("joint.position", recorded.q),
                         ("joint.velocity", np.gradient(recorded.q, recorded.time, axis=0))):
        source = builder.AddSystem(TrajectorySource(
            PiecewisePolynomial.ZeroOrderHold(t_rec, values.T)))
        builder.Connect(source.get_output_port(), controller.GetInputPort(name))
    simulator = Simulator(builder.Build())
    period = 1.0 / loaded.scenario.controller.rate_hz
    simulator.AdvanceTo(period)  # loads the compiled kernels
    block, per_tick = 100, []
    t = simulator.get_context().get_time()
    end = recorded.time[-1] - recorded.time[0]
    while t + block * period <= end:
        started = time.perf_counter()
        t += block * period
        simulator.AdvanceTo(t)
        per_tick.append((time.perf_counter() - started) / block * 1e6)
    return {"name": "controller_tick", "per_tick_us": statistics.median(per_tick),
            "per_tick_us_p95": float(np.percentile(per_tick, 95)),
            "ticks": len(per_tick) * block, "wall_s_median": statistics.median(per_tick) * 1e-6}


def case_floor(ticks: int = 2000) -> dict:
    """Calibration: seven trivial Python LeafSystems with one 100 Hz update each (Eval an
    input, write a state) — the framework's floor per tick on this machine at this moment
    (median over blocks of 100 ticks), to read the other figures against (shared machines
    vary)."""
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder, LeafSystem
    from pydrake.systems.primitives import ConstantVectorSource

    class Trivial(LeafSystem):
        def __init__(self):
            super().__init__()
            self.u = self.DeclareVectorInputPort("u", 4)
            self.x = self.DeclareDiscreteState(4)
            self.DeclareStateOutputPort("y", self.x)
            self.DeclarePeriodicDiscreteUpdateEvent(0.01, 0.0, self.update)

        def update(self, context, state):
            state.get_mutable_vector(self.x).get_mutable_value()[:] = self.u.Eval(context)

    builder = DiagramBuilder()
    source = builder.AddSystem(ConstantVectorSource([1.0, 2.0, 3.0, 4.0]))
    for _ in range(7):
        builder.Connect(source.get_output_port(), builder.AddSystem(Trivial()).u)
    simulator = Simulator(builder.Build())
    simulator.AdvanceTo(0.01)
    block, blocks = 100, []  # the median of blocks: one machine stall does not move it
    for _ in range(max(1, ticks // block)):
        started = time.perf_counter()
        simulator.AdvanceTo(simulator.get_context().get_time() + 0.01 * block)
        blocks.append((time.perf_counter() - started) / block * 1e6)
    per_tick = statistics.median(blocks)
    return {"name": "drake_python_floor", "per_tick_us": per_tick,
            "wall_s_median": per_tick * 1e-6 * ticks}


def _busy_loop(iterations: int) -> float:
    """CPU-bound pure Python work (for the machine's own parallel speed-up)."""
    total = 0
    for i in range(iterations):
        total += i * i
    return float(total)


def case_parallel_floor(iterations: int) -> dict:
    """Calibration: the speed-up this machine itself gives for two independent CPU-bound
    loops in two processes — the ceiling for any parallel run here."""
    import multiprocessing

    started = time.perf_counter()
    for _ in range(2):
        _busy_loop(iterations)
    serial = time.perf_counter() - started
    with multiprocessing.get_context("spawn").Pool(2) as pool:
        pool.map(_busy_loop, [1, 1])  # start the workers before timing
        started = time.perf_counter()
        pool.map(_busy_loop, [iterations, iterations])
        parallel = time.perf_counter() - started
    return {"name": "parallel_floor", "wall_s_median": parallel, "wall_s_serial": serial,
            "jobs": 2, "speedup": serial / parallel}


def case_comparison(scenario: str, cycles: int | None) -> dict:
    """The four-variant comparison with one worker and with one per core: wall times and the
    parallel speed-up."""
    from hapc_drake.comparison.runner import run_variants

    loaded = load_scenario(scenario)
    source = Path(loaded.scenario_file)
    with tempfile.TemporaryDirectory() as tmp:
        if cycles is not None:  # a shorter copy of the scenario for --quick
            text = source.read_text().replace("cycles: 32", f"cycles: {cycles}")
            short = Path(tmp) / source.name
            short.write_text(text)
            source = short
        walls = {}
        for jobs in (1, os.cpu_count() or 1):
            started = time.perf_counter()
            run_variants(str(source), loaded.scenario.variants, Path(tmp) / f"jobs{jobs}", jobs)
            walls[jobs] = time.perf_counter() - started
    serial, parallel = walls[1], walls[max(walls)]
    return {"name": "comparison_parallel", "wall_s_median": parallel, "wall_s_serial": serial,
            "jobs": max(walls), "speedup": serial / parallel,
            "variants": loaded.scenario.variants}


SWEEP_SPEC = """name: sweep_throughput
scenario: high_low_error
duration_s: {duration}
seeds: {seeds}
grid:
  controller.phi_e: [0.9, 0.95, 0.98, 0.99]
"""


def case_sweep_throughput(quick: bool) -> dict:
    """Cases per minute of `hapc sweep` on a LocalCluster of 1 and of 2 workers (workers
    warmed up first: they import and load the kernels once), and the per-case overhead
    (build, first tick, summary) beside the simulation itself."""
    from hapc_drake.sweeping.runner import connect, run_cases
    from hapc_drake.sweeping.spec import load_sweep

    with tempfile.TemporaryDirectory() as tmp:
        spec = Path(tmp) / "throughput.yaml"
        spec.write_text(SWEEP_SPEC.format(duration=5 if quick else 20,
                                          seeds=[1, 2] if quick else [1, 2, 3, 4]))
        cases = [(c.id, c.loaded, None) for c in load_sweep(str(spec)).cases]
    rates, walls, overhead = {}, {}, []
    for workers in (1, 2):
        cluster = connect(None, workers)
        try:
            run_cases(cluster, cases[:workers], lambda _: None)  # warm-up
            results: list = []
            started = time.perf_counter()
            run_cases(cluster, cases, results.append)
            walls[workers] = time.perf_counter() - started
        finally:
            cluster.close()
        rates[workers] = 60.0 * len(cases) / walls[workers]
        overhead += [r.wall_s["case"] - r.wall_s["simulate"] for r in results if r.summary]
    return {"name": "sweep_throughput", "wall_s_median": walls[2], "wall_s_serial": walls[1],
            "jobs": 2, "speedup": walls[1] / walls[2], "cases": len(cases),
            "cases_per_minute": rates, "overhead_s_median": float(np.median(overhead))}


def case_opensim(osim: Path, duration_s: float) -> dict:
    """The OpenSim peer (see hapc_drake.bench.opensim_peer), following the same reference motion
    when it is at hand; raises PeerUnavailable without opensim."""
    from hapc_drake.bench.opensim_peer import MOTION_FILE, run_opensim_peer
    from hapc_drake.config.data_files import reference_dir

    motion = reference_dir() / MOTION_FILE
    result = run_opensim_peer(osim, duration_s=duration_s,
                              reference_mot=motion if motion.is_file() else None)
    result.setdefault("wall_s_median", result.get("wall_s"))
    return result


def run_bench(quick: bool, osim: Path, say: Callable[[str], None] = print) -> dict:
    """Every case; the OpenSim peer is skipped (and said so) when opensim is not installed."""
    hle = load_scenario("high_low_error")
    cases = [case_floor()]
    say("case hapc_high_low_error ...")
    duration = 10.0 if quick else None
    cases.append(case_scenario("hapc_high_low_error", hle, 1 if quick else 5, duration))
    say("case pilot_experiment_10min ...")
    pilot = load_scenario("pilot_experiment")
    cases.append(case_scenario("pilot_experiment_10min", pilot, 1, 60.0 if quick else None))
    say("case treadmill_walking ...")  # the walking patient: no converged reference yet
    cases.append(case_scenario("treadmill_walking", load_scenario("treadmill_walking"),
                               1 if quick else 3, duration, reference=False))
    say("case controller_tick ...")
    cases.append(case_controller_tick(hle, 10.0 if quick else 60.0))
    say("case comparison_parallel ...")
    cases.append(case_parallel_floor(10_000_000 if quick else 60_000_000))
    cases.append(case_comparison("controller_comparison", 3 if quick else None))
    say("case sweep_throughput ...")
    cases.append(case_sweep_throughput(quick))
    say("case opensim_peer ...")
    from hapc_drake.bench.opensim_peer import PeerUnavailable

    peer_duration = next(c for c in cases if c["name"] == "hapc_high_low_error")["simulated_s"]
    try:
        peer = case_opensim(osim, peer_duration)
        cases.append(peer)
        ours = next(c for c in cases if c["name"] == "hapc_high_low_error")
        ours["vs_opensim"] = peer["wall_s_median"] / ours["wall_s_median"]
    except (PeerUnavailable, FileNotFoundError) as why:  # no opensim, or no model file
        say(f"  skipped opensim_peer: {why}")
        cases.append({"name": "opensim_peer", "skipped": str(why)})
    return {"machine": machine(), "quick": quick, "cases": cases}


def _cell(case: dict, key: str, fmt: str) -> str:
    value = case.get(key)
    return "–".rjust(int(fmt.split(".")[0])) if value is None else format(value, fmt)


def table(result: dict) -> str:
    """The cases as a plain-text table."""
    lines = [f"{'case':26s} {'wall s (median)':>16s} {'x real time':>12s} {'µs/tick':>9s} "
             f"{'vs OpenSim':>11s}  notes"]
    for c in result["cases"]:
        if "skipped" in c:
            lines.append(f"{c['name']:26s} {'skipped':>16s}  {c['skipped']}")
            continue

        notes = []
        if "per_tick_floors" in c:
            notes.append(f"{c['per_tick_floors']:.2f} floors/tick = "
                         f"{c['realtime_factor_at_nominal_floor']:.0f}× at a "
                         f"{NOMINAL_FLOOR_US:g} µs floor")
        if "accuracy_vs_reference" in c:
            a = c["accuracy_vs_reference"]
            verdict = (f"all {a['metrics']} within {100 * a['tolerance']:g} %" if a["all_within"]
                       else "NOT all within " f"{100 * a['tolerance']:g} %")
            notes.append(f"vs reference: {verdict}, worst {a['worst']['name']} "
                         f"{100 * a['worst']['relative']:+.2f} %")
        if "speedup" in c:
            notes.append(f"{c['jobs']} jobs: speed-up {c['speedup']:.2f}x "
                         f"(serial {c['wall_s_serial']:.1f} s)")
        if "cases_per_minute" in c:
            per = c["cases_per_minute"]
            notes.append(f"{c['cases']} cases: {per[1]:.0f}/min on 1 worker, {per[2]:.0f}/min "
                         f"on 2; per-case overhead {c['overhead_s_median']:.2f} s")
        lines.append(f"{c['name']:26s} {_cell(c, 'wall_s_median', '16.3f')} "
                     f"{_cell(c, 'realtime_factor', '12.1f')} {_cell(c, 'per_tick_us', '9.1f')} "
                     f"{_cell(c, 'vs_opensim', '11.1f')}  {'; '.join(notes)}")
    m = result["machine"]
    lines.append(f"machine: {m['cpu']}, {m['cores']} cores, Python {m['python']}")
    return "\n".join(lines)
