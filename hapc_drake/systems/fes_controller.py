"""FesController: the adaptive FES law u_f = μ·γ·K_f·Δq̄_f (paper eqs. 4–5) with the
controller's own estimate of activation and fatigue, and the per-phase γ ILC (eqs. 11–13)."""

import numpy as np
from pydrake.systems.framework import LeafSystem

from hapc_drake.laws.dead_zone import dead_zone_all
from hapc_drake.laws.fes_law import fes_gain, stimulate
from hapc_drake.laws.ilc import update_gain
from hapc_drake.laws.jit import jit
from hapc_drake.muscle_bank import MuscleBank, MuscleStateModel, muscle_states_step
from hapc_drake.systems import layout as L
from hapc_drake.systems.ilc_memory import accumulate, close_cycles


class FesController(LeafSystem):
    """Inputs `tracking`, `gait`; state outputs `fes.pulse_width` (µs, per channel), `fitness`
    (estimated μ) and `telemetry` = [a (k), γ_stance (k), γ_swing (k), Δq_f (4, rad),
    rms_fes (8, last closed cycle, per phase and joint), then the controller's memory:
    ȧ (k), Σ Δq_f² (8), samples (8), cycles seen (2)].

    `enabled=False` (EPC) keeps every channel at 0 µs; `adaptive=False` (HPC) holds γ = γ⁰.
    """

    def __init__(self, bank: MuscleBank, *, period_s: float, r_db: float, r_fesb0: float,
                 normaliser: float, phi: float, gamma0: float, stim_frequency_hz: float,
                 enabled: bool = True, adaptive: bool = True):
        super().__init__()
        k = bank.size
        self._bank, self._k = bank, k
        self._model = MuscleStateModel(bank, period_s, stim_frequency_hz)
        self._K_f = fes_gain(bank.u_thr, bank.u_sat, r_fesb0)
        self._r_db, self._normaliser, self._phi = r_db, normaliser, phi
        self._enabled, self._adaptive = enabled, adaptive
        leg = L.LEG_OF_JOINT[bank.joint]
        # Index into γ = [stance (k), swing (k)] for every (phase_right, phase_left).
        self._gamma_index = np.array([[np.where(leg == 0, pr, pl) * k + np.arange(k)
                                       for pl in (0, 1)] for pr in (0, 1)])
        # Entry of each muscle's joint in a per-(phase, joint) array, stance then swing.
        self._muscle_entry = (bank.joint, bank.joint + L.N_JOINTS)
        self._tracking = self.DeclareVectorInputPort("tracking", L.TRACKING_SIZE)
        self._gait = self.DeclareVectorInputPort("gait", L.GAIT_SIZE)
        self._pw = self.DeclareDiscreteState(np.zeros(k))
        self._mu = self.DeclareDiscreteState(np.ones(k))
        self._tel = self.DeclareDiscreteState(np.concatenate(
            [np.zeros(k), np.full(2 * k, gamma0), np.zeros(4 + 8), np.zeros(k + 18)]))
        self.DeclareStateOutputPort("fes.pulse_width", self._pw)
        self.DeclareStateOutputPort("fitness", self._mu)
        self.DeclareStateOutputPort("telemetry", self._tel)
        self.DeclarePeriodicDiscreteUpdateEvent(period_s, 0.0, self._update)

    def _learn(self, gamma: np.ndarray, rms_tel: np.ndarray, sum_sq: np.ndarray,
               count: np.ndarray, ended: list[bool]) -> None:
        """Cycle end: γ ← φγ + (1 − φ)·rms per muscle and phase, for the legs that ended."""
        rms, closed, learn = close_cycles(sum_sq, count, ended, self._normaliser)
        rms_tel[closed] = rms[closed]
        if not self._adaptive:
            return
        k = self._k
        for phase, entry in enumerate(self._muscle_entry):
            rows = learn[entry]
            g = gamma[phase * k:(phase + 1) * k]
            g[rows] = update_gain(g[rows], rms[entry][rows], self._phi)

    def _update(self, context, discrete_state) -> None:
        # discrete_state starts as a copy of the current state: update it in place.
        k, b, m = self._k, self._bank, self._model
        gait = self._gait.Eval(context)
        pw = discrete_state.get_mutable_vector(self._pw).get_mutable_value()
        mu = discrete_state.get_mutable_vector(self._mu).get_mutable_value()
        tel = discrete_state.get_mutable_vector(self._tel).get_mutable_value()
        seen = tel[-2:]
        ended = [gait[2] > seen[0], gait[3] > seen[1]]
        if ended[0] or ended[1]:
            mem = tel[3 * k + 12:]
            self._learn(tel[k:3 * k], tel[3 * k + 4:3 * k + 12], mem[k:k + 8],
                        mem[k + 8:k + 16], ended)
            seen[:] = gait[2:4]
        fes_tick(self._tracking.Eval(context)[L.ERR], int(gait[0]), int(gait[1]), self._r_db,
                 self._enabled, b.joint, b.direction, self._gamma_index, self._K_f, b.u_thr,
                 b.u_sat, b.cap, b.mu_min, b.t_fat, b.t_rec, m.rho, m.dt, m.coef, pw, mu, tel)


@jit
def fes_tick(err, phase_right, phase_left, r_db, enabled, joint, direction, gamma_index, K_f,
             u_thr, u_sat, cap, mu_min, t_fat, t_rec, rho, dt, coef, pw, mu, tel) -> None:
    """One tick of the FES controller in place (telemetry layout as in FesController):
    Δq_f = dead-zone(ε, r_db), accumulate it for the ILC, stimulate, then advance the
    estimated activation and fitness with the pulse widths just commanded."""
    k = pw.shape[0]
    gamma, dq_f = tel[k:3 * k], tel[3 * k:3 * k + 4]
    memory = tel[3 * k + 12:]  # [ȧ (k), Σ Δq_f² (8), samples (8), cycles seen (2)]
    adot, sum_sq, count = memory[:k], memory[k:k + 8], memory[k + 8:k + 16]
    dead_zone_all(err, r_db, dq_f)
    accumulate(sum_sq, count, dq_f, phase_right, phase_left)
    pw[:] = 0.0
    if enabled:
        stimulate(dq_f, joint, direction, mu, gamma, gamma_index[phase_right, phase_left],
                  K_f, u_thr, u_sat, cap, pw)
    muscle_states_step(tel[:k], adot, mu, pw, u_thr, u_sat, mu_min, t_fat, t_rec, rho, dt,
                       coef)
