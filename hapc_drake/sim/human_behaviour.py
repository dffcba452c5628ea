"""The simulated patient's intention: their own trajectory (reference + behaviour deviation) at
their own cadence, and the inverse-dynamics feed-forward torque they would need for it."""

import functools
from dataclasses import dataclass

import numpy as np
from pydrake.multibody.tree import MultibodyForces

from hapc_drake.body.plant import joint_index_maps, model_for_computations
from hapc_drake.config.scenario import Behaviour, HumanConfig
from hapc_drake.config.subject import Subject
from hapc_drake.controller.reference_path import ReferencePath
from hapc_drake.laws.jit import jit
from hapc_drake.packed import VectorLayout
from hapc_drake.ports import N_JOINTS
from hapc_drake.sim.walking import walking_table

GRID = 200  # samples of one cycle in the precomputed tables
LEG_PHASE_OFFSET = np.array([0.0, 0.0, 0.5, 0.5])  # left leg half a cycle behind the right
JOINT_KIND = np.array([0, 1, 0, 1])  # 0 hip, 1 knee per JOINT_NAMES entry
# A row of an intent table's `packed` array (one phase sample, 4 joints each part).
INTENT_ROW = VectorLayout("intent table row", q=N_JOINTS, dq=N_JOINTS, deviation=N_JOINTS,
                          G=N_JOINTS, H=N_JOINTS, extension=N_JOINTS, flexion=N_JOINTS)
# The parts' first columns, as plain ints the compiled `voluntary_torque` freezes.
Q0, DQ0, DEV0, G0, H0, EXT0, FLEX0 = (INTENT_ROW.parts[p].start for p in (
    "q", "dq", "deviation", "G", "H", "extension", "flexion"))


def raised_cosine(phase: np.ndarray, centre: float, width: float) -> np.ndarray:
    """Smooth periodic bump: 1 at `centre`, 0 beyond ±`width` (cycle fractions)."""
    d = np.abs((np.asarray(phase) - centre + 0.5) % 1.0 - 0.5)
    return np.where(d < width, 0.5 * (1.0 + np.cos(np.pi * d / width)), 0.0)


def deviation(behaviour: Behaviour, phase: np.ndarray) -> np.ndarray:
    """Offset (rad) of the intended trajectory from the reference, shape (len(phase), 4)."""
    leg_phase = np.asarray(phase)[:, None] + LEG_PHASE_OFFSET[None, :]
    out = np.zeros_like(leg_phase)
    for d in behaviour.deviations:
        kind = 0 if d.joint == "hip" else 1
        columns = kind == JOINT_KIND
        out[:, columns] += np.deg2rad(d.amplitude_deg) * raised_cosine(
            leg_phase[:, columns], d.phase, d.width)
    return out


def deficit_scale(behaviour: Behaviour, phase: np.ndarray, action: str) -> np.ndarray:
    """The fraction (len(phase), 4) of their torque of `action` (extension: < 0, flexion: > 0)
    the patient can produce at each joint: each deficit of that action lowers it towards its
    `strength` over a raised-cosine window of the leg's phase (several multiply)."""
    leg_phase = np.asarray(phase)[:, None] + LEG_PHASE_OFFSET[None, :]
    out = np.ones_like(leg_phase)
    for d in behaviour.deficits:
        if d.action != action:
            continue
        columns = (0 if d.joint == "hip" else 1) == JOINT_KIND
        window = raised_cosine(leg_phase, d.phase, d.width)
        out *= 1.0 - (1.0 - d.strength) * window * columns[None, :]
    return out


@jit
def voluntary_torque(packed: np.ndarray, phase: float, amplitude: float, omega: float,
                     feedforward_scale: float, stiffness_scale: float, kp: np.ndarray,
                     kd: np.ndarray, strength: np.ndarray, q: np.ndarray, v: np.ndarray,
                     out: np.ndarray) -> None:
    """out (4,) ← the human's torque at phase φ of a cycle with cadence ω (cycles/s):
    feed-forward G + ω²H of the intended trajectory, plus a compliant PD towards it (the
    deviation scaled by this cycle's `amplitude`), weakened by the behaviour's deficits of
    the torque's action (extension < 0, flexion > 0), capped at ±strength (N·m).

    `packed` rows are phase samples on a uniform grid (last row = first, closing the cycle),
    each laid out as INTENT_ROW."""
    x = (phase % 1.0) * (packed.shape[0] - 1)
    i = int(x)
    f = x - i
    row0, row1 = packed[i], packed[i + 1]
    for j in range(q.shape[0]):
        q_int = row0[Q0 + j] + f * (row1[Q0 + j] - row0[Q0 + j])
        dev = row0[DEV0 + j] + f * (row1[DEV0 + j] - row0[DEV0 + j])
        v_int = (row0[DQ0 + j] + f * (row1[DQ0 + j] - row0[DQ0 + j])) * omega
        ff = (row0[G0 + j] + f * (row1[G0 + j] - row0[G0 + j])
              + omega * omega * (row0[H0 + j] + f * (row1[H0 + j] - row0[H0 + j])))
        q_int += (amplitude - 1.0) * dev
        tau = feedforward_scale * ff + stiffness_scale * (
            kp[j] * (q_int - q[j]) + kd[j] * (v_int - v[j]))
        weak = EXT0 if tau < 0.0 else FLEX0
        tau *= row0[weak + j] + f * (row1[weak + j] - row0[weak + j])
        out[j] = min(max(tau, -strength[j]), strength[j])


@dataclass(frozen=True)
class IntentTable:
    """One behaviour's cycle on a uniform phase grid (GRID rows, 4 joints): intended q (rad),
    dq/dφ (rad per cycle), deviation (rad), gravity torque G and inertial torque per unit
    squared cadence H (N·m), so that τ_ff(φ, ω) = G(φ) + ω²·H(φ) with ω in cycles/s, and the
    fractions of their extension and flexion torque the patient can produce (deficits)."""

    q: np.ndarray
    dq: np.ndarray
    deviation: np.ndarray
    G: np.ndarray
    H: np.ndarray
    extension: np.ndarray
    flexion: np.ndarray

    @functools.cached_property
    def packed(self) -> np.ndarray:
        """All parts side by side (rows laid out as INTENT_ROW) with the first row repeated at
        the end (see `voluntary_torque`)."""
        packed = np.hstack([getattr(self, part) for part in INTENT_ROW.parts])
        return np.ascontiguousarray(np.vstack([packed, packed[:1]]))

    def sample(self, phase: float | np.ndarray) -> tuple[np.ndarray, ...]:
        """Linear interpolation of (q, dq, deviation, G, H, extension, flexion) at a phase in
        [0, 1), or at each of an array of phases (each part then has a row per phase)."""
        x = (np.asarray(phase) % 1.0) * GRID
        i = x.astype(int)
        row = self.packed[i] + (x - i)[..., None] * (self.packed[i + 1] - self.packed[i])
        return tuple(row[..., part] for part in INTENT_ROW.parts.values())


def intent_table(path: ReferencePath, behaviour: Behaviour, subject: Subject,
                 walking: bool = False) -> IntentTable:
    """Intended trajectory and the feed-forward torque for it: walking, the recorded
    person's torques on the treadmill (hapc_drake.sim.walking) scaled to the subject's mass ×
    height, with the behaviour's deficits; suspended, its inverse dynamics on the subject's
    leg + exo model."""
    phase = np.arange(GRID) / GRID
    leg_phase = phase[:, None] + LEG_PHASE_OFFSET[None, :]
    columns = np.arange(len(JOINT_KIND))
    base = [path.at(leg_phase, derivative=d)[:, columns, JOINT_KIND] for d in (0, 1, 2)]
    dev = deviation(behaviour, phase)
    step = 1.0 / GRID
    dev_d1 = (np.roll(dev, -1, 0) - np.roll(dev, 1, 0)) / (2 * step)
    dev_d2 = (np.roll(dev, -1, 0) - 2 * dev + np.roll(dev, 1, 0)) / step**2
    q, dq, ddq = base[0] + dev, base[1] + dev_d1, base[2] + dev_d2
    weak = {a: deficit_scale(behaviour, phase, a) for a in ("extension", "flexion")}
    if walking:
        table = walking_table()
        recorded = np.where(JOINT_KIND == 0, table.at(table.hip, leg_phase),
                            table.at(table.knee, leg_phase))
        G = subject.mass_kg * subject.height_m * recorded
        return IntentTable(q=q, dq=dq, deviation=dev, G=G, H=np.zeros_like(G), **weak)

    plant, context = model_for_computations(subject)
    q_index, v_index = joint_index_maps(plant)
    forces = MultibodyForces(plant)
    G, H = np.zeros_like(q), np.zeros_like(q)
    qp, vp, ap = (np.zeros(plant.num_positions()), np.zeros(plant.num_velocities()),
                  np.zeros(plant.num_velocities()))

    def inverse_dynamics() -> np.ndarray:
        plant.CalcForceElementsContribution(context, forces)  # gravity
        return plant.CalcInverseDynamics(context, ap, forces)[v_index]

    for row in range(GRID):
        qp[q_index] = q[row]
        plant.SetPositions(context, qp)
        vp[:], ap[:] = 0.0, 0.0
        plant.SetVelocities(context, vp)
        G[row] = inverse_dynamics()
        vp[v_index], ap[v_index] = dq[row], ddq[row]
        plant.SetVelocities(context, vp)
        H[row] = inverse_dynamics() - G[row]
    return IntentTable(q=q, dq=dq, deviation=dev, G=G, H=H, **weak)


@dataclass(frozen=True)
class CycleSchedule:
    """The human's seeded cycle-to-cycle variability: period (s), deviation amplitude factor
    and behaviour index of every cycle, and the cycle start times (s)."""

    period: np.ndarray
    amplitude: np.ndarray
    behaviour: np.ndarray
    start: np.ndarray

    @property
    def duration(self) -> float:
        """Total time of all cycles (s)."""
        return float(self.start[-1] + self.period[-1])


def cycle_schedule(human: HumanConfig, seed: int) -> CycleSchedule:
    """Draw every cycle's period and amplitude (normal, clipped to ±3σ) from `seed`."""
    rng = np.random.default_rng(seed)
    behaviour = np.concatenate([np.full(b.cycles, i) for i, b in enumerate(human.behaviours)])
    n = len(behaviour)
    period = human.cycle_period_s * (1 + human.period_cv * np.clip(rng.standard_normal(n), -3, 3))
    amplitude = 1 + human.amplitude_cv * np.clip(rng.standard_normal(n), -3, 3)
    start = np.concatenate([[0.0], np.cumsum(period)[:-1]])
    return CycleSchedule(period=period, amplitude=np.maximum(amplitude, 0.0),
                         behaviour=behaviour, start=start)
