"""The stimulated muscles' shared state step, excitation → activation dynamics → Riener
fatigue, per channel: the controller's estimate, the simulated subject's true muscles and the
identification's forward model all run this one kernel."""

import numpy as np

from hapc_drake.laws.activation import ActivationModel, activation_step, excitation
from hapc_drake.laws.fatigue import fitness_step, frequency_factor
from hapc_drake.laws.jit import jit


@jit
def muscle_states_step(a: np.ndarray, adot: np.ndarray, mu: np.ndarray, pulse_width: np.ndarray,
                       u_thr: np.ndarray, u_sat: np.ndarray, mu_min: np.ndarray,
                       t_fat: np.ndarray, t_rec: np.ndarray, rho: np.ndarray, dt: float,
                       coef: np.ndarray) -> None:
    """[a, ȧ, μ] of every channel advanced in place by dt with `pulse_width` held (fatigue
    uses the activation at the start of the step)."""
    for m in range(a.shape[0]):
        e = excitation(pulse_width[m], u_thr[m], u_sat[m])
        mu[m] = fitness_step(mu[m], a[m], mu_min[m], t_fat[m], t_rec[m], rho[m], dt)
        a[m], adot[m] = activation_step(a[m], adot[m], e, coef[m])


# Rows of MuscleStateModel.table: the per-channel constants of muscle_states_step in one array
# (one argument of the agents' compiled ticks instead of six).
U_THR, U_SAT, MU_MIN, T_FAT, T_REC, RHO = range(6)


@jit
def muscle_states_tick(a: np.ndarray, adot: np.ndarray, mu: np.ndarray,
                       pulse_width: np.ndarray, table: np.ndarray, dt: float,
                       coef: np.ndarray) -> None:
    """`muscle_states_step` with its per-channel constants read from `table`
    (MuscleStateModel.table)."""
    muscle_states_step(a, adot, mu, pulse_width, table[U_THR], table[U_SAT], table[MU_MIN],
                       table[T_FAT], table[T_REC], table[RHO], dt, coef)


class MuscleStateModel:
    """The per-channel constants `muscle_states_step` needs for a period dt: the frequency
    factor ρ and the activation step coefficients (the bank holds the rest)."""

    def __init__(self, bank, dt: float, stim_frequency_hz: float):
        """`bank`: per-channel arrays t_rise, t_fall, t_e, beta (a config MuscleBank)."""
        self.bank = bank
        self.dt = dt
        self.rho = np.atleast_1d(frequency_factor(stim_frequency_hz, bank.beta))
        self.coef = ActivationModel(bank.t_rise, bank.t_fall, bank.t_e, dt).coef
        self.table = np.ascontiguousarray(np.vstack(
            [bank.u_thr, bank.u_sat, bank.mu_min, bank.t_fat, bank.t_rec,
             np.broadcast_to(self.rho, bank.u_thr.shape)]))
