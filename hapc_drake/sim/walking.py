"""The recorded person's walking on the treadmill: their joint torques per unit mass × height,
the ankle schedule and the ground reactions over one gait cycle (models/walking_torques.csv),
and their derivation (tools/derive_walking_torques.py)."""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput, TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

from hapc_drake.body.plant import (
    REFERENCE_HEIGHT_M,
    REFERENCE_MASS_KG,
    SDF_JOINT,
    add_leg_plant,
)
from hapc_drake.body.treadmill import (
    GRAVITY_M_S2,
    exo_mass_kg,
    harness_force_n,
    stand_on_belt,
    treadmill_parts,
)
from hapc_drake.config.data_files import models_dir
from hapc_drake.config.scenario import PlantConfig, TreadmillConfig
from hapc_drake.config.subject import Subject
from hapc_drake.controller.reference_path import default_path
from hapc_drake.ports import JOINT_NAMES
from hapc_drake.sim.ground_reactions import GROUND_REACTIONS, GroundReactions

WALKING_FILE = "walking_torques.csv"
COLUMNS = ("phase", "hip_nm_per_kg_m", "knee_nm_per_kg_m", "ankle_deg", "grf_vertical_bw",
           "grf_fore_aft_bw")
DERIVATION_PERIOD_S = 1.1  # the simulated human's default cycle period
DERIVATION_STEP_S = 1e-3
SERVO = (3000.0, 60.0, 1000.0)  # kp N·m/rad, kd N·m·s/rad, limit N·m: hold the motion
CYCLES, AVERAGED = 8, 4  # cycles walked, of which the last are averaged
GRID = 100  # phase samples written
SPEED_ITERATIONS, SPEED_TOLERANCE_N = 6, 1.0  # the secant search for the steady belt speed


@dataclass(frozen=True)
class WalkingTable:
    """One cycle of the right leg (the left is half a cycle behind) on a uniform phase grid:
    hip and knee torques (N·m per kg·m of body mass × height, flexion +), ankle angle (rad,
    dorsiflexion +), the foot's vertical and fore-aft ground reaction (body weights)."""

    phase: np.ndarray
    hip: np.ndarray
    knee: np.ndarray
    ankle: np.ndarray
    grf_vertical: np.ndarray
    grf_fore_aft: np.ndarray

    def at(self, column: np.ndarray, phase: np.ndarray) -> np.ndarray:
        """Periodic linear interpolation of a column at phases (cycle fractions)."""
        closed = np.append(self.phase, 1.0)
        return np.interp(np.mod(phase, 1.0), closed, np.append(column, column[0]))


@functools.lru_cache(maxsize=1)
def walking_table() -> WalkingTable:
    """The bundled walking table."""
    return read_walking_csv(models_dir() / WALKING_FILE)


def read_walking_csv(file: Path) -> WalkingTable:
    """Read a walking table (COLUMNS; lines starting with # are comments)."""
    lines = [ln.strip() for ln in Path(file).read_text(encoding="utf-8").splitlines()]
    lines = [ln for ln in lines if ln and not ln.startswith("#")]
    header = tuple(lines[0].split(","))
    if header != COLUMNS:
        raise ValueError(f"{file}: columns must be {','.join(COLUMNS)}")
    rows = np.array([[float(v) for v in ln.split(",")] for ln in lines[1:]])
    return WalkingTable(rows[:, 0], rows[:, 1], rows[:, 2], np.deg2rad(rows[:, 3]), rows[:, 4],
                        rows[:, 5])


def desired_motion(ankle: Callable[[np.ndarray], np.ndarray], period_s: float, cycles: int,
                   n_actuators: int, actuated: list[str]) -> PiecewisePolynomial:
    """The servos' desired state [q, v] (actuator order) over `cycles`, cubic in time."""
    path = default_path()
    t = np.arange(0.0, cycles * period_s + 1e-9, 0.005)
    x = np.zeros((2 * n_actuators, len(t)))
    for leg, offset in (("r", 0.0), ("l", 0.5)):
        phase = t / period_s + offset
        hk = path.at(phase)
        dhk = path.at(phase, 1) / period_s
        a = ankle(phase)
        da = np.gradient(a, t)
        for name, q, v in ((f"hip_{leg}", hk[:, 0], dhk[:, 0]),
                           (f"knee_{leg}", hk[:, 1], dhk[:, 1]),
                           (f"ankle_{leg}", a, da)):
            k = actuated.index(name)
            x[k], x[n_actuators + k] = q, v
    return PiecewisePolynomial.CubicShapePreserving(t, x, zero_end_point_derivatives=False)


def walk_with_servos(ankle, speed: float):
    """The generic subject walked along the path by stiff servos on a belt at `speed` (m/s):
    (sample times, the leg motors' torques, the ground reactions, motor joint names)."""
    subject = Subject(mass_kg=REFERENCE_MASS_KG, height_m=REFERENCE_HEIGHT_M)
    builder = DiagramBuilder()
    treadmill = TreadmillConfig(suspended=False)  # at full load
    plant = add_leg_plant(builder, subject, PlantConfig(time_step_s=DERIVATION_STEP_S),
                          treadmill, servo=SERVO)
    model = plant.GetModelInstanceByName("leg_h3")
    parts = treadmill_parts(plant, model)
    actuators = [plant.get_joint_actuator(i) for i in plant.GetJointActuatorIndices(model)]
    actuated = [a.joint().name() for a in actuators]
    trajectory = desired_motion(ankle, DERIVATION_PERIOD_S, CYCLES, len(actuators), actuated)
    source_block = builder.AddSystem(TrajectorySource(trajectory))
    builder.Connect(source_block.get_output_port(), plant.get_desired_state_input_port(model))
    belt = builder.AddSystem(ConstantVectorSource([0.0, -speed]))
    builder.Connect(belt.get_output_port(), plant.get_desired_state_input_port(parts.belt))
    for instance, size in ((model, len(actuators)), (parts.belt, 1)):
        zero = builder.AddSystem(ConstantVectorSource(np.zeros(size)))
        builder.Connect(zero.get_output_port(), plant.get_actuation_input_port(instance))
    harness = np.zeros(plant.num_velocities())
    harness[parts.rail_v] = harness_force_n(treadmill, subject.mass_kg,
                                            exo_mass_kg(plant))
    builder.Connect(builder.AddSystem(ConstantVectorSource(harness)).get_output_port(),
                    plant.get_applied_generalized_force_input_port())
    grf = builder.AddSystem(GroundReactions(plant))
    builder.Connect(plant.get_contact_results_output_port(), grf.get_input_port())
    torque_log = LogVectorOutput(plant.get_net_actuation_output_port(model), builder,
                                 DERIVATION_STEP_S)
    grf_log = LogVectorOutput(grf.get_output_port(), builder, DERIVATION_STEP_S)
    diagram = builder.Build()
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    plant_context = plant.GetMyMutableContextFromRoot(context)
    start = trajectory.value(0.0).ravel()
    for k, name in enumerate(actuated):
        plant.GetJointByName(name, model).set_angle(plant_context, start[k])
    stand_on_belt(plant, plant_context)
    plant.GetJointByName("belt").set_translation_rate(plant_context, -speed)
    simulator.AdvanceTo(CYCLES * DERIVATION_PERIOD_S)

    return (torque_log.FindLog(context).sample_times(), torque_log.FindLog(context).data(),
            grf_log.FindLog(context).data(), actuated)


def steady_mean(t: np.ndarray, values: np.ndarray) -> float:
    """The mean of a logged signal over the averaged (last) cycles."""
    return float(values[t >= (CYCLES - AVERAGED) * DERIVATION_PERIOD_S].mean())


def derive_walking(ankle: Callable[[np.ndarray], np.ndarray], source: str
                   ) -> tuple[WalkingTable, str]:
    """Walk the generic subject along the path on the treadmill with stiff servos, on the belt
    speed at which the feet push neither forward nor back on average (steady walking); returns
    the table and its CSV text (see tools/derive_walking_torques.py)."""
    subject = Subject(mass_kg=REFERENCE_MASS_KG, height_m=REFERENCE_HEIGHT_M)
    speeds, pushes = [], []
    speed = 1.2
    for _ in range(SPEED_ITERATIONS):
        t, torques, forces, actuated = walk_with_servos(ankle, speed)
        speeds.append(speed)
        pushes.append(steady_mean(t, forces[GROUND_REACTIONS.fore_aft].sum(axis=0)))
        if len(speeds) == 1:
            speed *= 1.05
        elif abs(pushes[-1]) < SPEED_TOLERANCE_N:
            break
        else:
            slope = (pushes[-1] - pushes[-2]) / (speeds[-1] - speeds[-2])
            speed = speeds[-1] - pushes[-1] / slope
    keep = t >= (CYCLES - AVERAGED) * DERIVATION_PERIOD_S
    phase = np.mod(t[keep] / DERIVATION_PERIOD_S, 1.0)
    bins = np.minimum((phase * GRID).astype(int), GRID - 1)

    def averaged(values: np.ndarray) -> np.ndarray:
        return np.bincount(bins, values[keep], GRID) / np.bincount(bins, None, GRID)

    speed = speeds[-1]
    per = subject.mass_kg * subject.height_m
    weight = subject.mass_kg * GRAVITY_M_S2
    table = WalkingTable(
        phase=np.arange(GRID) / GRID,
        hip=averaged(torques[actuated.index(SDF_JOINT[JOINT_NAMES[0]])]) / per,
        knee=averaged(torques[actuated.index(SDF_JOINT[JOINT_NAMES[1]])]) / per,
        ankle=ankle(np.arange(GRID) / GRID),
        grf_vertical=averaged(forces[GROUND_REACTIONS.vertical][0]) / weight,
        grf_fore_aft=averaged(forces[GROUND_REACTIONS.fore_aft][0]) / weight)  # the right foot
    header = [
        "# The recorded person's walking on the treadmill, one gait cycle of the right leg (the",
        "# left is half a cycle behind), phase 0 = the reference path's heel strike.",
        "# Columns: phase [cycle fraction]; hip and knee joint torque [N·m per kg of body mass",
        "# per m of height; flexion +], the inverse dynamics of the motion with the contact",
        "# model's ground reactions; ankle_deg [deg, dorsiflexion +], the H3's ankle schedule;",
        "# the foot's vertical (up +) and fore-aft (forward +) ground reaction [body weights].",
        f"# Derived for gait10dof18musc's {subject.mass_kg:g} kg, {subject.height_m:g} m subject "
        f"wearing the H3 links, at full load, cycle period {DERIVATION_PERIOD_S:g} s, belt "
        f"{speed:.3f} m/s;",
        f"# motion: {source} (reference_path.csv's cycle), OpenSim project, CC BY 3.0.",
        "# Generated by tools/derive_walking_torques.py; do not edit by hand.",
        ",".join(COLUMNS)]
    rows = [f"{p:.2f},{h:.5f},{k:.5f},{np.rad2deg(a):.4f},{v:.4f},{f:.4f}"
            for p, h, k, a, v, f in zip(table.phase, table.hip, table.knee, table.ankle,
                                        table.grf_vertical, table.grf_fore_aft, strict=True)]
    return table, "\n".join(header + rows) + "\n"
