"""Benchmark peer: the same kind of simulation as the 64-cycle HAPC scenario, in OpenSim.

    python -m hapc_drake.bench.opensim_peer [--osim PATH] [--duration S | --quick] [--sine]
                                      [--reference-mot PATH] [--no-controller] [--accuracy A]

(`hapc bench` runs it as its `opensim_peer` case.)

OpenSim's gait10dof18musc (18 Millard muscles, compliant tendons) with the pelvis locked 1 m
above the ground (gravity on, feet hanging free), the ankles and the lumbar joint locked at 0
(our model has neither), CoordinateActuators at both hips and knees standing in for the H3
(control = torque in N·m, clamped to ±50) and a Python controller in the loop at 100 Hz: a PD
towards a periodic hip/knee reference (one cycle of subject01_walk_IK.mot stretched to 1.1 s,
or sinusoids), and FES excitations of the monoarticular hip/knee muscles proportional to the
error. The Manager is stepped in 10 ms intervals and the controls are held between ticks.
`--no-controller` times the plain forward simulation with constant controls instead.

`opensim` is an optional extra (`pip install .[peer]`): without it `run_opensim_peer` raises
`PeerUnavailable` and `main()` says so and exits 0, so a runner can skip only this case. The
model (CC BY 3.0) is not in the repository; its path is an argument.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import re
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np

from hapc_drake.config.data_files import reference_dir

MODEL_FILE = "gait10dof18musc.osim"  # in `reference_dir()`, with the walking motion
MOTION_FILE = "subject01_walk_IK.mot"

DURATION_S = 70.2  # the 64-cycle scenario
QUICK_S = 5.0
RATE_HZ = 100.0
CYCLE_PERIOD_S = 1.1  # the scenario's cycle period; the reference is stretched to it
ACCURACY = 1e-3
INTEGRATOR = "RungeKuttaMerson"  # OpenSim's default

PELVIS_HEIGHT_M = 1.0  # as the Drake plant's body-weight-support frame; nothing to touch
LOCKED = {"pelvis_tilt": 0.0, "pelvis_tx": 0.0, "pelvis_ty": PELVIS_HEIGHT_M,
          "ankle_angle_r": 0.0, "ankle_angle_l": 0.0, "lumbar_extension": 0.0}
JOINTS = ("hip_flexion_r", "knee_angle_r", "hip_flexion_l", "knee_angle_l")  # H3 bus order
INERTIA = np.array([1.0, 0.5, 1.0, 0.5])  # kg·m², hip and knee, for the damping
K_PD = 340.0  # N·m/rad, the scenario's K⁰
B_PD = 2.0 * np.sqrt(K_PD * INERTIA)  # critical damping
TORQUE_LIMIT = 50.0  # N·m, the H3 clamp
# FES: (muscle, joint index, sign of the error it corrects). OpenSim's knee angle is negative
# in flexion, so the extensor (vasti) answers a positive knee error, the flexor a negative one.
FES_MUSCLES = (("iliopsoas_r", 0, +1), ("glut_max_r", 0, -1),
               ("vasti_r", 1, +1), ("bifemsh_r", 1, -1),
               ("iliopsoas_l", 2, +1), ("glut_max_l", 2, -1),
               ("vasti_l", 3, +1), ("bifemsh_l", 3, -1))
FES_GAIN = 3.0  # excitation per rad of error: full excitation at about 19°
MIN_EXCITATION = 0.01


class PeerUnavailable(RuntimeError):  # noqa: N818 (the name the runner expects)
    """OpenSim is not installed here: the peer case cannot run and should be skipped."""


def _import_opensim():
    try:
        import opensim
    except ImportError as exc:  # the wheel also fails this way when its libraries are missing
        raise PeerUnavailable(
            f"opensim not installed: pip install .[peer]; skipping the peer case ({exc})"
        ) from exc
    return opensim


# --- the reference ------------------------------------------------------------------------

def sine_reference(period_s: float = CYCLE_PERIOD_S) -> Callable[[float], tuple]:
    """Hip and knee sinusoids with roughly gait-like ranges (rad; knee negative in flexion)."""
    w = 2.0 * math.pi / period_s
    mean = np.radians([10.0, -30.0, 10.0, -30.0])
    amp = np.radians([25.0, 30.0, 25.0, 30.0])
    phase = np.array([0.0, -0.6, math.pi, math.pi - 0.6])

    def ref(t: float) -> tuple[np.ndarray, np.ndarray]:
        arg = w * t + phase
        return mean + amp * np.sin(arg), amp * w * np.cos(arg)
    return ref


def mot_reference(mot: Path, period_s: float = CYCLE_PERIOD_S) -> Callable[[float], tuple]:
    """One gait cycle of an IK .mot (degrees), between two right-knee flexion peaks, stretched
    to `period_s` and repeated; linear interpolation, its slope as the reference velocity."""
    lines = mot.read_text().splitlines()
    end = next(i for i, ln in enumerate(lines) if ln.strip().lower() == "endheader")
    columns = lines[end + 1].split()
    data = np.loadtxt(lines[end + 2:])
    t = data[:, 0]
    q = np.radians(data[:, [columns.index(j) for j in JOINTS]])
    knee = q[:, 1]
    peaks = [i for i in range(1, len(t) - 1)
             if knee[i] < knee[i - 1] and knee[i] <= knee[i + 1] and knee[i] < np.radians(-50)]
    if len(peaks) < 2:
        raise ValueError(f"{mot}: could not find one gait cycle (two right-knee flexion peaks)")
    i0, i1 = peaks[0], peaks[1]
    phase = (t[i0:i1 + 1] - t[i0]) / (t[i1] - t[i0])
    cycle = q[i0:i1 + 1].copy()
    cycle[-1] = cycle[0]  # close the loop
    slope = np.diff(cycle, axis=0) / (np.diff(phase)[:, None] * period_s)

    def ref(time_s: float) -> tuple[np.ndarray, np.ndarray]:
        s = (time_s / period_s) % 1.0
        k = min(int(np.searchsorted(phase, s, side="right")) - 1, len(slope) - 1)
        frac = (s - phase[k]) / (phase[k + 1] - phase[k])
        return cycle[k] + frac * (cycle[k + 1] - cycle[k]), slope[k]
    return ref


# --- the model ----------------------------------------------------------------------------

def build_model(osim, osim_path: Path):
    """Load the model, lock the pelvis, ankles and lumbar, add the exo's CoordinateActuators
    and one PrescribedController of Constant functions, one per actuator (22)."""
    model = osim.Model(str(osim_path))
    coords = model.updCoordinateSet()
    for name, value in LOCKED.items():
        coord = coords.get(name)
        coord.setDefaultValue(value)
        coord.setDefaultLocked(True)
    for joint in JOINTS:
        act = osim.CoordinateActuator(joint)
        act.setName(f"exo_{joint}")
        act.setOptimalForce(1.0)  # control = torque, N·m
        act.setMinControl(-TORQUE_LIMIT)
        act.setMaxControl(TORQUE_LIMIT)
        model.addForce(act)
    controller = osim.PrescribedController()
    controller.setName("python_in_the_loop")
    forces = model.getForceSet()
    names = []
    for i in range(forces.getSize()):
        act = osim.ScalarActuator.safeDownCast(forces.get(i))
        if act is None:
            continue
        names.append(act.getName())
        controller.addActuator(act)
        controller.prescribeControlForActuator(act.getName(), osim.Constant(MIN_EXCITATION))
    model.addController(controller)
    return model, controller, names


@contextlib.contextmanager
def _stdout_to(path: str) -> Iterator[None]:
    """Send the C++ stdout (OpenSim's console log) to `path` for a moment."""
    sys.stdout.flush()
    saved = os.dup(1)
    target = os.open(path, os.O_WRONLY)
    try:
        os.dup2(target, 1)
        yield
    finally:
        os.dup2(saved, 1)
        os.close(saved)
        os.close(target)


def _integrate_counting(osim, manager, t_end: float):
    """manager.integrate(t_end), reading the integrator's cumulative step counts from
    OpenSim's log (the Python wrapper does not expose the integrator itself)."""
    sink = osim.StringLogSink()
    osim.Logger.addSink(sink)
    try:
        with _stdout_to(os.devnull):
            osim.Logger.setLevelString("info")
            try:
                state = manager.integrate(t_end)
            finally:
                osim.Logger.setLevelString("error")
    finally:
        osim.Logger.removeSink(sink)
    log = sink.getString()
    steps = re.findall(r"steps taken / attempted: (\d+) / (\d+)", log)
    realizations = re.findall(r"number of realizations: (\d+)", log)
    stats = {}
    if steps:
        stats["steps_taken"], stats["steps_attempted"] = (int(v) for v in steps[-1])
    if realizations:
        stats["realizations"] = int(realizations[-1])
    return state, stats


# --- the run ------------------------------------------------------------------------------

def run_opensim_peer(osim_path: Path, duration_s: float = DURATION_S, rate_hz: float = RATE_HZ,
                     reference_mot: Path | None = None, *, python_controller: bool = True,
                     accuracy: float = ACCURACY) -> dict:
    """Simulate `duration_s` of the peer and time it (the integration loop only; loading the
    model and the initial muscle equilibrium are `startup_s`; `cpu_s` is the loop's process
    time). Raises PeerUnavailable without opensim and FileNotFoundError, naming the path
    tried, without the model. `python_controller=False` integrates in one call with the
    initial constant controls (excitation 0.01, no torque): the plain forward simulation."""
    osim = _import_opensim()
    osim_path = Path(osim_path)
    if not osim_path.is_file():
        raise FileNotFoundError(f"OpenSim model not found: {osim_path} (pass --osim PATH)")
    if reference_mot is not None and not Path(reference_mot).is_file():
        raise FileNotFoundError(f"reference .mot not found: {reference_mot}")
    ref = mot_reference(Path(reference_mot)) if reference_mot else sine_reference()
    osim.Logger.setLevelString("error")  # no per-call integration report, no missing meshes

    started = time.perf_counter()
    model, controller, names = build_model(osim, osim_path)
    state = model.initSystem()
    coords = model.getCoordinateSet()
    joints = [coords.get(j) for j in JOINTS]
    q0, qd0 = ref(0.0)
    for coord, q, qd in zip(joints, q0, qd0, strict=True):
        coord.setValue(state, float(q), False)
        coord.setSpeedValue(state, float(qd))
    model.assemble(state)
    functions = controller.get_ControlFunctions()
    constants = {name: osim.Constant.safeDownCast(functions.get(i))
                 for i, name in enumerate(names)}
    exo = [constants[f"exo_{j}"] for j in JOINTS]
    fes = [(constants[m], j, sign) for m, j, sign in FES_MUSCLES]
    model.equilibrateMuscles(state)
    manager = osim.Manager(model)
    manager.setIntegratorMethod(getattr(osim.Manager, f"IntegratorMethod_{INTEGRATOR}"))
    manager.setIntegratorAccuracy(accuracy)
    manager.setWriteToStorage(False)  # its default stores every step: several times slower
    state.setTime(0.0)
    manager.initialize(state)
    startup_s = time.perf_counter() - started

    n_ticks = max(1, round(duration_s * rate_hz))
    dt = 1.0 / rate_hz
    sq_err, samples = 0.0, 0
    q = np.empty(4)
    qd = np.empty(4)
    started, cpu_started = time.perf_counter(), time.process_time()
    if python_controller:
        for k in range(n_ticks):
            for i, coord in enumerate(joints):
                q[i] = coord.getValue(state)
                qd[i] = coord.getSpeedValue(state)
            q_ref, qd_ref = ref(k * dt)
            err = q_ref - q
            torque = np.clip(K_PD * err + B_PD * (qd_ref - qd), -TORQUE_LIMIT, TORQUE_LIMIT)
            for const, tau in zip(exo, torque, strict=True):
                const.setValue(float(tau))
            for const, j, sign in fes:
                const.setValue(min(1.0, max(MIN_EXCITATION, FES_GAIN * sign * err[j])))
            sq_err += float(err @ err)
            samples += 4
            if k < n_ticks - 1:
                state = manager.integrate((k + 1) * dt)
    state, stats = _integrate_counting(osim, manager, n_ticks * dt)  # the last (or only) call
    wall_s = time.perf_counter() - started
    cpu_s = time.process_time() - cpu_started  # less sensitive to other load on the machine

    simulated_s = state.getTime()
    result = {"name": "opensim_peer", "wall_s": round(wall_s, 3),
              "simulated_s": round(simulated_s, 3),
              "realtime_factor": round(simulated_s / wall_s, 2), "cpu_s": round(cpu_s, 3),
              "integrator": INTEGRATOR, "accuracy": accuracy,
              "opensim_version": osim.GetVersion(), "muscles": model.getMuscles().getSize(),
              "controller_rate_hz": rate_hz if python_controller else None,
              "python_controller": python_controller,
              "reference": str(reference_mot) if reference_mot else "sine",
              "startup_s": round(startup_s, 3)}
    result.update(stats)
    if samples:
        result["rms_error_deg"] = round(math.degrees(math.sqrt(sq_err / samples)), 2)
    return result


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    folder = reference_dir()
    parser.add_argument("--osim", type=Path, default=folder / MODEL_FILE,
                        help=f"the gait10dof18musc model (default {folder / MODEL_FILE})")
    parser.add_argument("--duration", type=float, default=DURATION_S,
                        help=f"simulated seconds (default {DURATION_S}, the 64 cycles)")
    parser.add_argument("--quick", action="store_true", help=f"simulate {QUICK_S} s only")
    parser.add_argument("--rate", type=float, default=RATE_HZ, help="controller rate, Hz")
    parser.add_argument("--reference-mot", type=Path, default=folder / MOTION_FILE,
                        help=f"IK .mot giving the reference cycle (default {folder / MOTION_FILE})")
    parser.add_argument("--sine", action="store_true", help="use sinusoids as the reference")
    parser.add_argument("--no-controller", action="store_true",
                        help="plain forward simulation with constant controls, no Python loop")
    parser.add_argument("--accuracy", type=float, default=ACCURACY)
    args = parser.parse_args(argv)
    duration = QUICK_S if args.quick else args.duration
    try:
        result = run_opensim_peer(args.osim, duration, args.rate,
                                  None if args.sine else args.reference_mot,
                                  python_controller=not args.no_controller,
                                  accuracy=args.accuracy)
    except PeerUnavailable as exc:
        print(exc, file=sys.stderr)
        return 0
    except FileNotFoundError as exc:
        print(f"opensim_peer: {exc}", file=sys.stderr)
        return 2
    print(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
