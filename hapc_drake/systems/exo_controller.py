"""ExoController: the exoskeleton's PD outside the FES band, τ = K·Δq_e + c_cr·√K·Δq̇_e
(paper eqs. 14–15), with the per-phase stiffness ILC (eqs. 16–18)."""

import numpy as np
from pydrake.systems.framework import LeafSystem

from hapc_drake.laws.exo_law import critical_damping_coefficient, exo_torques
from hapc_drake.laws.ilc import update_stiffness
from hapc_drake.laws.jit import jit
from hapc_drake.systems import layout as L
from hapc_drake.systems.ilc_memory import ACCUMULATOR_INDEX, accumulate, close_cycles

RATE_FILTER_HZ = 15.0  # cut-off of the first-order filter on the sampled Δq̇_e


class ExoController(LeafSystem):
    """Inputs `tracking`, `gait`, `r_fesb` (rad); state outputs `exo.torque` (N·m) and
    `telemetry` = [K (8, per phase and joint, N·m/rad), Δq_e (4, rad), rms_exo (8, last
    closed cycle), then the controller's memory: Σ Δq_e² (8), samples (8), cycles seen (2),
    previous Δq_e (4), filtered Δq̇_e (4)].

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
        self._tracking = self.DeclareVectorInputPort("tracking", L.TRACKING_SIZE)
        self._gait = self.DeclareVectorInputPort("gait", L.GAIT_SIZE)
        self._r_fesb = self.DeclareVectorInputPort("r_fesb", 1)
        self._torque = self.DeclareDiscreteState(np.zeros(L.N_JOINTS))
        self._tel = self.DeclareDiscreteState(
            np.concatenate([np.full(L.JOINT_PHASE_SIZE, K0), np.zeros(4 + 8), np.zeros(26)]))
        self.DeclareStateOutputPort("exo.torque", self._torque)
        self.DeclareStateOutputPort("telemetry", self._tel)
        self.DeclarePeriodicDiscreteUpdateEvent(period_s, 0.0, self._update)

    def _update(self, context, discrete_state) -> None:
        # discrete_state starts as a copy of the current state: update it in place.
        gait = self._gait.Eval(context)
        torque = discrete_state.get_mutable_vector(self._torque).get_mutable_value()
        tel = discrete_state.get_mutable_vector(self._tel).get_mutable_value()
        K, rms_tel, sum_sq, count, seen = tel[:8], tel[12:20], tel[20:28], tel[28:36], tel[36:38]
        ended = [gait[2] > seen[0], gait[3] > seen[1]]
        if ended[0] or ended[1]:
            rms, closed, learn = close_cycles(sum_sq, count, ended, self._normaliser)
            rms_tel[closed] = rms[closed]
            if self._adaptive:
                K[learn] = update_stiffness(K[learn], rms[learn], self._phi, self._K0)
            seen[:] = gait[2:4]
        exo_tick(self._tracking.Eval(context)[L.ERR], int(gait[0]), int(gait[1]),
                 self._r_fesb.Eval(context)[0], self._r_db, self._fes_joints, self._c_cr,
                 self._limit, self._dt, self._alpha, self._enabled, torque, tel)


@jit
def exo_tick(err, phase_right, phase_left, r_fesb, r_db, fes_joints, c_cr, limit, dt, alpha,
             enabled, torque, tel) -> None:
    """One tick of the exoskeleton controller in place (telemetry layout as in
    ExoController): band per joint, Δq_e and the PD torque, and the ILC accumulation."""
    K, dq_e, sum_sq, count = tel[:8], tel[8:12], tel[20:28], tel[28:36]
    rate_memory = tel[38:46].reshape(2, 4)
    band = r_db + fes_joints * (r_fesb - r_db)
    exo_torques(err, band, K, ACCUMULATOR_INDEX[phase_right, phase_left], c_cr, limit, dt,
                alpha, rate_memory, dq_e, torque)
    accumulate(sum_sq, count, dq_e, phase_right, phase_left)
    if not enabled:
        torque[:] = 0.0
