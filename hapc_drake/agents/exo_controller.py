"""ExoController: the exoskeleton's PD outside the FES band, τ = K·Δq_e + c_cr·√K·Δq̇_e
(paper eqs. 14–15), with the per-phase stiffness ILC (eqs. 16–18)."""

import numpy as np
from pydrake.systems.framework import LeafSystem

from hapc_drake.agents.gait_fsm import GAIT
from hapc_drake.agents.ilc_memory import (
    ACCUMULATOR_INDEX,
    accumulate,
    close_ended_cycles,
)
from hapc_drake.agents.path_tracker import TRACKING
from hapc_drake.laws.exo_law import critical_damping_coefficient, exo_torques
from hapc_drake.laws.ilc import update_stiffness
from hapc_drake.laws.jit import jit
from hapc_drake.packed import VectorLayout
from hapc_drake.ports import JOINT_PHASE_SIZE, N_JOINTS, N_LEGS

RATE_FILTER_HZ = 15.0  # cut-off of the first-order filter on the sampled Δq̇_e

# The `telemetry` output: what the controller used and learned (per (phase, joint) entries
# phase-major, see agents.joints).
EXO_TELEMETRY = VectorLayout(
    "exo telemetry",
    stiffness=JOINT_PHASE_SIZE,  # K per phase and joint (N·m/rad)
    dq_e=N_JOINTS,  # Δq_e this tick (rad)
    rms=JOINT_PHASE_SIZE,  # rms(Δq_e/r_db) of the last closed cycle, per phase and joint
)
# The controller's own memory (a state of its own, not an output).
EXO_MEMORY = VectorLayout(
    "exo memory",
    sum_sq=JOINT_PHASE_SIZE,  # Σ Δq_e² over the current cycle, per phase and joint
    count=JOINT_PHASE_SIZE,  # samples in those sums
    cycles_seen=N_LEGS,  # the gait FSM's cycle count at the last update, per leg
    dq_prev=N_JOINTS,  # the previous tick's Δq_e (rad)
    rate=N_JOINTS,  # filtered Δq̇_e (rad/s)
)


class ExoController(LeafSystem):
    """Inputs `tracking`, `gait`, `r_fesb` (rad); state outputs `exo.torque` (N·m) and
    `telemetry` (layout EXO_TELEMETRY); its memory is the state EXO_MEMORY.

    The band of a joint is r_fesb where FES acts on that joint, else the dead band r_db.
    `enabled=False` (FPC) commands 0 N·m; `adaptive=False` (HPC) holds K = K⁰.
    """

    def __init__(self, joint_inertia: np.ndarray, fes_joints: np.ndarray, *, period_s: float,
                 r_db: float, normaliser: float, phi: float, K0: float, torque_limit: float,
                 enabled: bool = True, adaptive: bool = True):
        super().__init__()
        self._c_cr = critical_damping_coefficient(np.asarray(joint_inertia, dtype=float))
        self._fes_joints = np.asarray(fes_joints, dtype=float)
        self._dt = period_s
        tau = 1.0 / (2.0 * np.pi * RATE_FILTER_HZ)
        self._alpha = period_s / (tau + period_s)
        self._r_db, self._normaliser, self._phi, self._K0 = r_db, normaliser, phi, K0
        self._limit, self._enabled, self._adaptive = torque_limit, enabled, adaptive
        self._tracking = self.DeclareVectorInputPort("tracking", TRACKING.size)
        self._gait = self.DeclareVectorInputPort("gait", GAIT.size)
        self._r_fesb = self.DeclareVectorInputPort("r_fesb", 1)
        self._torque = self.DeclareDiscreteState(np.zeros(N_JOINTS))
        self._tel = self.DeclareDiscreteState(EXO_TELEMETRY.pack(stiffness=K0))
        self._memory = self.DeclareDiscreteState(EXO_MEMORY.pack())
        self.DeclareStateOutputPort("exo.torque", self._torque)
        self.DeclareStateOutputPort("telemetry", self._tel)
        self.DeclarePeriodicDiscreteUpdateEvent(period_s, 0.0, self._update)

    def _update(self, context, discrete_state) -> None:
        # discrete_state starts as a copy of the current state: update it in place.
        T, M = EXO_TELEMETRY, EXO_MEMORY
        gait = self._gait.Eval(context)
        torque = discrete_state.get_mutable_value(self._torque)
        tel = discrete_state.get_mutable_value(self._tel)
        mem = discrete_state.get_mutable_value(self._memory)
        K, sum_sq, count = tel[T.stiffness], mem[M.sum_sq], mem[M.count]
        cycle = close_ended_cycles(gait[GAIT.cycle], mem[M.cycles_seen], sum_sq, count,
                                   gait[GAIT.complete], self._normaliser, tel[T.rms])
        if cycle is not None and self._adaptive:
            rms, learn = cycle
            K[learn] = update_stiffness(K[learn], rms[learn], self._phi, self._K0)
        phase = gait[GAIT.phase]
        exo_tick(self._tracking.Eval(context)[TRACKING.err], int(phase[0]), int(phase[1]),
                 self._r_fesb.Eval(context)[0], self._r_db, self._fes_joints, self._c_cr,
                 self._limit, self._dt, self._alpha, self._enabled, K, tel[T.dq_e], sum_sq,
                 count, mem[M.dq_prev], mem[M.rate], torque)


@jit
def exo_tick(err, phase_right, phase_left, r_fesb, r_db, fes_joints, c_cr, limit, dt, alpha,
             enabled, K, dq_e, sum_sq, count, dq_prev, rate, torque) -> None:
    """One tick of the exoskeleton controller in place: band per joint, Δq_e and the PD
    torque, and the ILC accumulation."""
    band = r_db + fes_joints * (r_fesb - r_db)
    exo_torques(err, band, K, ACCUMULATOR_INDEX[phase_right, phase_left], c_cr, limit, dt,
                alpha, dq_prev, rate, dq_e, torque)
    accumulate(sum_sq, count, dq_e, phase_right, phase_left)
    if not enabled:
        torque[:] = 0.0
