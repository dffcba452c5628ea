"""Moment arms, lengths and Hill parameters of the gait1018 muscles the FES channels drive,
from models/muscles_gait1018.yaml (derived from OpenSim's gait10dof18musc, CC BY 3.0), or from
the muscles file of the subject's own model (`hapc model import`)."""

import functools
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pydrake.common.yaml import yaml_load

from hapc_drake.body.plant import REFERENCE_HEIGHT_M
from hapc_drake.config.data_files import models_dir
from hapc_drake.config.model_folder import MUSCLES_FILE
from hapc_drake.config.subject import Subject
from hapc_drake.laws.hill import (
    active_force_length,
    fibre_state,
    force_velocity,
    pennation_cosine,
)
from hapc_drake.laws.jit import jit

GEOMETRY_FILE = "muscles_gait1018.yaml"


@dataclass(frozen=True)
class MuscleGeometry:
    """One monoarticular muscle: sweep over its joint (rad, our sign) and Hill parameters."""

    joint: str
    angles: np.ndarray
    mtu_length: np.ndarray
    moment_arm: np.ndarray
    max_force: float
    optimal_fiber_length: float
    tendon_slack_length: float
    pennation: float
    max_velocity: float  # optimal fibre lengths per second

    def scaled(self, length_scale: float) -> "MuscleGeometry":
        """The same muscle on a segment scaled by `length_scale` (lengths, moment arms)."""
        return MuscleGeometry(
            self.joint, self.angles, self.mtu_length * length_scale,
            self.moment_arm * length_scale, self.max_force,
            self.optimal_fiber_length * length_scale, self.tendon_slack_length * length_scale,
            self.pennation, self.max_velocity)


@functools.lru_cache(maxsize=8)
def load_geometry(model: str = "") -> dict[str, MuscleGeometry]:
    """All monoarticular muscles of the bundled geometry file (or of the imported model's
    folder `model`), by model muscle name."""
    file = Path(model) / MUSCLES_FILE if model else models_dir() / GEOMETRY_FILE
    data = yaml_load(filename=str(file))["muscles"]
    result = {}
    for name, m in data.items():
        if len(m["joints"]) != 1:
            continue  # biarticular muscles are not FES targets in this model
        sweep = m["joints"][0]
        result[name] = MuscleGeometry(
            joint=sweep["joint"], angles=np.deg2rad(sweep["angles_deg"]),
            mtu_length=np.array(sweep["mtu_length_m"]), moment_arm=np.array(sweep["moment_arm_m"]),
            max_force=m["max_isometric_force_n"], optimal_fiber_length=m["optimal_fiber_length_m"],
            tendon_slack_length=m["tendon_slack_length_m"], pennation=m["pennation_angle_rad"],
            max_velocity=m["max_contraction_velocity_lopt_per_s"])
    return result


def subject_geometry(subject: Subject) -> dict[str, MuscleGeometry]:
    """The FES muscles of the subject's model: an imported model's as they are, else the
    bundled ones scaled by height (as the plant is)."""
    if subject.model:
        return load_geometry(subject.model)
    scale = subject.height_m / REFERENCE_HEIGHT_M
    return {name: g.scaled(scale) for name, g in load_geometry().items()}


@jit
def muscle_torques(q: np.ndarray, v: np.ndarray, drive: np.ndarray, joint: np.ndarray,
                   start: float, step: float, capacity: np.ndarray, velocity_gain: np.ndarray,
                   out: np.ndarray) -> None:
    """out (4,) ← joint torques of muscles driven at `drive` = a·μ each (rigid-tendon Hill:
    drive·capacity(q)·f_V(gain(q)·q̇), tables on a uniform angle grid from `start`)."""
    out[:] = 0.0
    last = capacity.shape[1] - 1
    for m in range(joint.shape[0]):
        j = joint[m]
        x = min(max((q[j] - start) / step, 0.0), last - 1e-9)
        i = int(x)
        f = x - i
        cap = capacity[m, i] + f * (capacity[m, i + 1] - capacity[m, i])
        gain = velocity_gain[m, i] + f * (velocity_gain[m, i + 1] - velocity_gain[m, i])
        out[j] += drive[m] * cap * force_velocity(gain * v[j])


@dataclass(frozen=True)
class TorqueTables:
    """Rigid-tendon Hill muscles reduced to tables on a uniform joint-angle grid, so a tick costs
    a lookup: active torque = a·μ·capacity(q)·f_V(velocity_gain(q)·q̇)."""

    start: float  # rad, first grid angle
    step: float  # rad
    capacity: np.ndarray  # (k, G) N·m at full activation and zero velocity
    velocity_gain: np.ndarray  # (k, G) normalised fibre velocity per rad/s of joint velocity


def torque_tables(geometry: list[MuscleGeometry], max_force: np.ndarray,
                  step: float = np.deg2rad(0.5)) -> TorqueTables:
    """Tables for muscles with the given recruited maximum forces (N), over −30°…120°."""
    grid = np.arange(np.deg2rad(-30.0), np.deg2rad(120.0) + step / 2, step)
    capacity, gain = [], []
    for g, force in zip(geometry, max_force, strict=True):
        arm = np.interp(grid, g.angles, g.moment_arm)
        length = np.interp(grid, g.angles, g.mtu_length)
        l_norm, v_per_unit = fibre_state(length, -arm, g.tendon_slack_length,
                                         g.optimal_fiber_length, g.pennation, g.max_velocity)
        cos_alpha = pennation_cosine(l_norm, g.pennation)
        capacity.append(force * active_force_length(l_norm) * cos_alpha * arm)
        gain.append(v_per_unit)  # fibre velocity is linear in the joint velocity
    shape = (len(geometry), len(grid))  # (k, G), also for k = 0
    return TorqueTables(float(grid[0]), float(step), np.reshape(capacity, shape),
                        np.reshape(gain, shape))
