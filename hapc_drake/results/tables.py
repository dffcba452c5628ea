"""Turn a run's 100 Hz logs into the results tables (ticks, cycles) and the paper's metrics,
and write the results folder. Degrees at this edge; the logs are SI."""

import csv
import json
from pathlib import Path

import numpy as np
from pydrake.common.yaml import yaml_dump_typed

from hapc_drake.agents.exo_controller import EXO_TELEMETRY
from hapc_drake.agents.fes_controller import fes_telemetry_layout
from hapc_drake.agents.gait_fsm import GAIT
from hapc_drake.agents.path_tracker import TRACKING
from hapc_drake.cli.common import quoted_name
from hapc_drake.config.scenario import LoadedScenario
from hapc_drake.config.subject import channel_group, channel_side
from hapc_drake.ports import JOINT_NAMES, JOINTS_OF_LEG, LEGS, N_JOINTS, PHASES, joint_phase_entry
from hapc_drake.results.opensim_files import write_opensim_files
from hapc_drake.results.ticks import Ticks
from hapc_drake.sim.fes_muscles import true_state_layout
from hapc_drake.sim.human import HUMAN_STATE, Feedback
from hapc_drake.sim.run_log import RunLog

JOINT_KINDS = ("hip", "knee")


def ticks_from_signals(time: np.ndarray, s: dict[str, np.ndarray], k: int) -> Ticks:
    """Per-tick tables from logged port values (rows = ticks). The simulation's sim.* signals
    are optional: without them (the rig) the true fitness is unknown (NaN) and the behaviour
    is 0."""
    tracking, fes_tel, exo_tel, gait = (s["tracking"], s["fes.telemetry"], s["exo.telemetry"],
                                        s["gait"])
    F, X = fes_telemetry_layout(k), EXO_TELEMETRY
    n = len(time)
    true = s.get("sim.true_muscle_state")
    human = s.get("sim.human_state")
    return Ticks(
        time=time,
        q=tracking[:, TRACKING.ref] - tracking[:, TRACKING.err],
        q_ref=tracking[:, TRACKING.ref],
        err=tracking[:, TRACKING.err],
        exo_torque=s["exo.torque"],
        pulse_width=s["fes.pulse_width"],
        activation=fes_tel[:, F.activation],
        fitness=s["fes.fitness"],
        true_fitness=(np.full((n, k), np.nan) if true is None
                      else true[:, true_state_layout(k).fitness]),
        gamma=fes_tel[:, F.gamma].reshape(-1, len(PHASES), k),
        stiffness=exo_tel[:, X.stiffness],
        rms_exo=exo_tel[:, X.rms],
        rms_fes=fes_tel[:, F.rms],
        r_fesb=s["r_fesb"][:, 0],
        phase=gait[:, GAIT.phase],
        cycle=gait[:, GAIT.cycle],
        complete=gait[:, GAIT.complete].reshape(-1, len(PHASES), len(LEGS)),
        behaviour=(np.zeros(n, dtype=int) if human is None
                   else human[:, HUMAN_STATE.behaviour][:, 0].astype(int)),
        human_torque=s.get("sim.human_torque"), fes_torque=s.get("sim.fes_torque"),
        grf=s.get("sim.ground_reactions"), body=s.get("sim.body_state"),
        q_intended=s.get("sim.intended_q"),
    )


def align(log: RunLog, k: int) -> Ticks:
    """The simulation's logs as per-tick tables (see Ticks; the first logged row, the state
    before any tick, is dropped)."""
    return ticks_from_signals(log.time[1:], {n: v[1:] for n, v in log.signals.items()}, k)


def tick_table(t: Ticks, channels: list[str]) -> tuple[list[str], list[np.ndarray]]:
    """Header and rows of ticks.csv (angles in degrees, torques N·m, pulse widths µs); the
    simulated subject's true fitness where the ticks hold it (a simulation, not the rig)."""
    header = ["time"]
    columns = [t.time]
    for j, name in enumerate(JOINT_NAMES):
        header += [f"q_{name}", f"q_ref_{name}", f"err_{name}", f"exo_torque_{name}"]
        columns += [np.rad2deg(t.q[:, j]), np.rad2deg(t.q_ref[:, j]), np.rad2deg(t.err[:, j]),
                    t.exo_torque[:, j]]
    truth = bool(np.isfinite(t.true_fitness).all())
    for m, name in enumerate(channels):
        header += [f"pw_{name}", f"act_{name}", f"fitness_{name}"]
        columns += [t.pulse_width[:, m], t.activation[:, m], t.fitness[:, m]]
        if truth:
            header.append(f"true_fitness_{name}")
            columns.append(t.true_fitness[:, m])
    header += ["r_fesb", "phase_right", "phase_left", "cycle_right", "cycle_left"]
    phases = np.array(PHASES)
    columns += [np.rad2deg(t.r_fesb), phases[t.phase[:, 0].astype(int)],
                phases[t.phase[:, 1].astype(int)], t.cycle[:, 0].astype(int),
                t.cycle[:, 1].astype(int)]
    for names, values, scale in physics_columns(t):
        header += names
        columns += [scale[i] * values[:, i] for i in range(len(names))]
    return header, columns


GRF_COLUMNS = ["grf_vertical_right_n", "grf_vertical_left_n", "grf_fore_aft_right_n",
               "grf_fore_aft_left_n", "cop_fore_aft_right_m", "cop_fore_aft_left_m"]
BODY_COLUMNS = ["pelvis_height_m", "ankle_right_deg", "ankle_left_deg"]


def physics_columns(t: Ticks) -> list[tuple[list[str], np.ndarray, np.ndarray]]:
    """The simulated subject's per-tick physics that `t` holds: (column names, values, each
    column's scale to the file's units) for the agents' torques, the ground reactions and the
    body."""
    out = []
    if t.q_intended is not None:
        out.append(([f"q_intended_{j}" for j in JOINT_NAMES], t.q_intended,
                    np.full(N_JOINTS, np.rad2deg(1.0))))
    for prefix, values in (("human_torque", t.human_torque), ("fes_torque", t.fes_torque)):
        if values is not None:
            out.append(([f"{prefix}_{j}_nm" for j in JOINT_NAMES], values, np.ones(N_JOINTS)))
    if t.grf is not None:
        out.append((GRF_COLUMNS, t.grf, np.ones(len(GRF_COLUMNS))))
    if t.body is not None:
        out.append((BODY_COLUMNS, t.body, np.array([1.0, np.rad2deg(1.0), np.rad2deg(1.0)])))
    return out


def cycle_header(channels: list[str]) -> tuple[list[str], dict[str, list], list[str]]:
    """Header of cycles.csv, the (channel index, muscle group) of each leg's channels, and the
    muscle groups in column order."""
    header = ["leg", "cycle", "t_start", "t_end"] + [f"complete_{p}" for p in PHASES]
    for joint in JOINT_KINDS:
        for phase in PHASES:
            header += [f"K_{joint}_{phase}", f"rms_exo_{joint}_{phase}",
                       f"rms_fes_{joint}_{phase}"]
    groups = {leg: [(m, channel_group(c)) for m, c in enumerate(channels)
                    if channel_side(c) == leg] for leg in LEGS}
    group_names = sorted({g for leg in LEGS for _, g in groups[leg]})
    header += [f"gamma_{g}_{phase}" for g in group_names for phase in PHASES]
    return header, groups, group_names


def cycle_row(t: Ticks, leg_index: int, z: int, t_start: float, end: int,
              groups: dict[str, list], group_names: list[str]) -> list:
    """The row of the leg's cycle z, which ended at tick `end` (the first tick of the next
    cycle): K and γ of tick end − 1 (used during the cycle), the RMS errors and which phases
    were complete of tick end + 1 (what the laws received at its end)."""
    leg = LEGS[leg_index]
    used, learned = end - 1, end + 1
    row = [leg, z, round(float(t_start), 3), round(float(t.time[end]), 3)]
    row += [int(t.complete[learned, p, leg_index]) for p in range(len(PHASES))]
    for kind_index in range(len(JOINT_KINDS)):
        j = JOINTS_OF_LEG[leg_index][kind_index]
        for phase_index in range(len(PHASES)):
            e = joint_phase_entry(phase_index, j)
            row += [t.stiffness[used, e], t.rms_exo[learned, e], t.rms_fes[learned, e]]
    gamma = {g: t.gamma[used, :, m] for m, g in groups[leg]}
    for g in group_names:
        row += list(gamma[g]) if g in gamma else ["", ""]
    return row


def cycle_rows(t: Ticks, channels: list[str]) -> tuple[list[str], list[list]]:
    """One row per completed gait cycle per leg: the K and γ used during it and the normalised
    RMS errors the ILC laws received at its end (so the next row holds what the laws give)."""
    header, groups, group_names = cycle_header(channels)
    rows = []
    for leg_index in range(len(LEGS)):
        ends = np.flatnonzero(np.diff(t.cycle[:, leg_index]) > 0) + 1  # first tick of next
        start = 0
        for z, end in enumerate(ends):
            if end + 1 >= len(t.time):
                break
            rows.append(cycle_row(t, leg_index, z, t.time[start], end, groups, group_names))
            start = end
    return header, rows


def _rms(x: np.ndarray) -> np.ndarray:
    return np.sqrt(np.mean(x * x, axis=0))


def _values(names, values: np.ndarray, digits: int) -> dict:
    return dict(zip(names, np.round(values, digits).tolist(), strict=True))


def metrics(t: Ticks, channels: list[str], mask: np.ndarray, truth: bool = True) -> dict:
    """The paper's metrics over the ticks in `mask`: RMS tracking error (deg) and RMS exo
    torque (N·m) per joint, RMS stimulation (µs) and mean fatigue 1 − μ per muscle; with
    `truth` (a simulated subject) also the true mean fatigue and the RMS error of the
    controller's μ estimate. None when the mask holds no tick (a behaviour not reached)."""
    if not mask.any():
        return None
    fatigue = 1.0 - t.fitness[mask].mean(axis=0)
    out = {
        "duration_s": round(float(mask.sum() * (t.time[1] - t.time[0])), 3),
        "rms_tracking_error_deg": _values(JOINT_NAMES, _rms(np.rad2deg(t.err[mask])), 4),
        "rms_exo_torque_nm": _values(JOINT_NAMES, _rms(t.exo_torque[mask]), 4),
        "rms_stimulation_us": _values(channels, _rms(t.pulse_width[mask]), 3),
        "mean_fatigue": _values(channels, fatigue, 5),
    }
    overall = {
        "rms_tracking_error_deg": float(_rms(np.rad2deg(t.err[mask]).ravel())),
        "rms_exo_torque_nm": float(_rms(t.exo_torque[mask].ravel())),
        "rms_stimulation_us": float(_rms(t.pulse_width[mask].ravel())) if channels else 0.0,
        "mean_fatigue": float(fatigue.mean()) if channels else 0.0,
    }
    if truth:
        true_fatigue = 1.0 - t.true_fitness[mask].mean(axis=0)
        miss = t.fitness[mask] - t.true_fitness[mask]
        out["mean_true_fatigue"] = _values(channels, true_fatigue, 5)
        out["rms_fitness_error"] = _values(channels, _rms(miss), 5)
        overall["mean_true_fatigue"] = float(true_fatigue.mean()) if channels else 0.0
        overall["rms_fitness_error"] = float(_rms(miss.ravel())) if channels else 0.0
    out["overall"] = overall
    return out


def summary(t: Ticks, loaded: LoadedScenario, wall_s: dict) -> dict:
    """summary.json: metrics for the whole run and for each behaviour of the human."""
    channels = loaded.scenario.channels
    behaviours = loaded.scenario.human.behaviours
    result = {
        "scenario": loaded.scenario.name,
        "variant": loaded.scenario.controller.variant,
        "units": {"rms_tracking_error_deg": "deg", "rms_exo_torque_nm": "N·m",
                  "rms_stimulation_us": "µs", "mean_fatigue": "1 − μ (controller estimate)",
                  "mean_true_fatigue": "1 − μ (simulated subject)",
                  "rms_fitness_error": "RMS of μ estimate − true μ (dimensionless)"},
        "cycles_completed": {leg: int(t.cycle[-1, i]) for i, leg in enumerate(LEGS)},
        "whole_run": metrics(t, channels, np.ones(len(t.time), dtype=bool)),
        "behaviours": {b.name: metrics(t, channels, t.behaviour == i)
                       for i, b in enumerate(behaviours)},
        "wall_time_s": {k: round(v, 3) for k, v in wall_s.items()},
    }
    treadmill = loaded.scenario.treadmill
    result["support"] = "suspended" if treadmill.suspended else "treadmill"
    result["body_weight_support"] = None if treadmill.suspended else treadmill.body_weight_support
    if t.human_torque is not None:
        at_limit = np.abs(t.human_torque) >= human_strength(loaded) - STRENGTH_TOLERANCE_NM
        for name, mask in (("whole_run", np.ones(len(t.time), dtype=bool)),
                           *((b.name, t.behaviour == i) for i, b in enumerate(behaviours))):
            part = result[name] if name == "whole_run" else result["behaviours"][name]
            if part is not None:
                part["human_at_strength_limit_fraction"] = _values(
                    JOINT_NAMES, at_limit[mask].mean(axis=0), 4)
        result["units"]["human_at_strength_limit_fraction"] = "fraction of ticks at the cap"
    return result


STRENGTH_TOLERANCE_NM = 1e-6  # the human's torque is clipped exactly to its cap


def human_strength(loaded: LoadedScenario) -> np.ndarray:
    """The simulated human's torque cap per joint (N·m), as the station builds it."""
    s = loaded.scenario
    feedback = (Feedback.suspended(s.human) if s.treadmill.suspended
                else Feedback.walking(loaded.subject, 1.0 / s.controller.rate_hz))
    return np.tile(feedback.strength, 2)


def _cell(value) -> str:
    return f"{value:.6g}" if isinstance(value, float) else str(value)


def _write_csv(path: Path, header: list[str], rows) -> None:
    """A CSV file from a header and rows of floats (6 significant digits) and labels."""
    with path.open("w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(header)
        writer.writerows([_cell(v) for v in row] for row in rows)


def write_results(out: Path, loaded: LoadedScenario, log: RunLog) -> dict:
    """Write ticks.csv, cycles.csv, summary.json, motion.mot and controls.sto (OpenSim),
    scenario.yaml (+ subject.yaml); return the summary. `out` must exist and be empty (the CLI
    guarantees it)."""
    channels = loaded.scenario.channels
    ticks = align(log, len(channels))
    header, columns = tick_table(ticks, channels)
    _write_csv(out / "ticks.csv", header, zip(*(np.asarray(c).tolist() for c in columns),
                                               strict=True))
    header, rows = cycle_rows(ticks, channels)
    _write_csv(out / "cycles.csv", header, rows)
    result = summary(ticks, loaded, log.wall_s)
    (out / "summary.json").write_text(json.dumps(result, indent=2) + "\n")
    write_opensim_files(out, ticks, loaded)
    write_inputs(out, loaded, "hapc simulate")
    return result


def write_inputs(out: Path, loaded: LoadedScenario, command: str) -> None:
    """scenario.yaml (resolved: every default filled in) and subject.yaml, so that the folder
    reruns itself with `command DIR/scenario.yaml`."""
    scenario = loaded.scenario
    resolved = type(scenario)(**{**scenario.__dict__, "subject": "subject.yaml"})
    # the file names are quoted if need be: a newline in one cannot break the YAML
    (out / "scenario.yaml").write_text(
        f"# Resolved scenario (from {quoted_name(loaded.scenario_file)}); rerun: {command} "
        f"{quoted_name(out / 'scenario.yaml')}\n" + yaml_dump_typed(resolved))
    (out / "subject.yaml").write_text(
        f"# Subject used (from {quoted_name(loaded.subject_file)})\n"
        + yaml_dump_typed(loaded.subject))
