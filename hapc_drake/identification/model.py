"""Forward model of the isometric test: pulse widths (µs) sampled every dt (s) → contact
force (N) = offset + F_max·a·μ, with the package's own laws (excitation, activation dynamics,
Riener fatigue) through `muscle_states_step`, the same step the simulated subject and the
controller's estimate use. The muscle starts rested: a = ȧ = 0, μ = 1."""

from __future__ import annotations

import dataclasses as dc

import numpy as np

from hapc_drake.config.subject import MuscleParams
from hapc_drake.laws.activation import ActivationModel
from hapc_drake.laws.fatigue import frequency_factor
from hapc_drake.laws.jit import jit
from hapc_drake.laws.muscle_states import muscle_states_step

# The fitted vector, in this order; units in the names (N, µs, s; μ_min and β dimensionless).
NAMES = ("f_max_n", "offset_n", "u_thr_us", "u_sat_us", "t_rise_s", "t_fall_s", "t_e_s",
         "t_fat_s", "t_rec_s", "mu_min", "beta")
MUSCLE_FIELDS = NAMES[2:]  # the ones that are MuscleParams fields (the subject file's)


@dc.dataclass(frozen=True)
class ModelOutput:
    """Force (N), activation a and fitness μ at each sample (state before that sample's step)."""

    force_n: np.ndarray
    activation: np.ndarray
    fitness: np.ndarray


@jit
def _run(pulse_width: np.ndarray, dt: float, u_thr: np.ndarray, u_sat: np.ndarray,
         mu_min: np.ndarray, t_fat: np.ndarray, t_rec: np.ndarray, rho: np.ndarray,
         coef: np.ndarray, a_out: np.ndarray, mu_out: np.ndarray) -> None:
    """One rested muscle through the pulse-width series; writes a and μ per sample."""
    a = np.zeros(1)
    adot = np.zeros(1)
    mu = np.ones(1)
    pw = np.zeros(1)
    for k in range(pulse_width.shape[0]):
        a_out[k] = a[0]
        mu_out[k] = mu[0]
        pw[0] = pulse_width[k]
        muscle_states_step(a, adot, mu, pw, u_thr, u_sat, mu_min, t_fat, t_rec, rho, dt, coef)


def simulate(theta: np.ndarray, pulse_width_us: np.ndarray, dt_s: float,
             stim_frequency_hz: float = 25.0) -> ModelOutput:
    """Force, a and μ for parameters `theta` (ordered as NAMES) and pulse widths held for dt_s
    each (sample k's pulse width acts over [t_k, t_k + dt_s); its force is the state at t_k)."""
    p = dict(zip(NAMES, np.asarray(theta, dtype=float), strict=True))

    def one(x: float) -> np.ndarray:
        return np.array([x], dtype=float)

    coef = ActivationModel(p["t_rise_s"], p["t_fall_s"], p["t_e_s"], dt_s).coef
    rho = np.atleast_1d(np.asarray(frequency_factor(stim_frequency_hz, p["beta"]), dtype=float))
    pw = np.ascontiguousarray(pulse_width_us, dtype=float)
    a, mu = np.empty_like(pw), np.empty_like(pw)
    _run(pw, float(dt_s), one(p["u_thr_us"]), one(p["u_sat_us"]), one(p["mu_min"]),
         one(p["t_fat_s"]), one(p["t_rec_s"]), rho, coef, a, mu)
    return ModelOutput(p["offset_n"] + p["f_max_n"] * a * mu, a, mu)


def theta_from(muscle: MuscleParams, f_max_n: float, offset_n: float = 0.0) -> np.ndarray:
    """The fitted vector for a subject-file muscle entry, F_max (N) and force offset (N)."""
    return np.array([f_max_n, offset_n, *(getattr(muscle, n) for n in MUSCLE_FIELDS)])


def muscle_from(theta: np.ndarray, base: MuscleParams) -> MuscleParams:
    """`base` (joint, direction, model_muscle, recruitment, cap) with the fitted fields."""
    p = dict(zip(NAMES, np.asarray(theta, dtype=float), strict=True))
    return dc.replace(base, **{n: float(p[n]) for n in MUSCLE_FIELDS})


def fatigue_equivalent(t_fat_s: float, t_rec_s: float, mu_min: float, beta: float,
                       beta_new: float, stim_frequency_hz: float) -> tuple[float, float]:
    """(T_fat', μ_min') that give exactly the same force as (T_fat, μ_min) when β → β_new at
    one stimulation frequency; NaN where no such pair exists.

    Riener's law depends on (ρ, T_fat, μ_min) only through ρ(1/T_rec − 1/T_fat) and
    ρ(μ_min/T_fat − 1/T_rec): writing load = ρ·a·μ, μ̇ = (1 − μ)/T_rec + a·μ·ρ(μ_min/T_fat −
    1/T_rec) + a·μ²·ρ(1/T_rec − 1/T_fat), and `fitness_step`'s exact step uses the same two
    combinations. So at one frequency β is not identifiable, and T_fat, μ_min follow it.
    """
    rho = float(frequency_factor(stim_frequency_hz, beta))
    rho_new = float(frequency_factor(stim_frequency_hz, beta_new))
    q = rho * (1.0 / t_rec_s - 1.0 / t_fat_s)
    p = rho * (mu_min / t_fat_s - 1.0 / t_rec_s)
    inv_fat = 1.0 / t_rec_s - q / rho_new
    if inv_fat <= 0.0:
        return float("nan"), float("nan")
    t_fat_new = 1.0 / inv_fat
    return t_fat_new, t_fat_new * (p / rho_new + 1.0 / t_rec_s)
