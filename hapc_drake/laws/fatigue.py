# ruff: noqa: N803, N806 - names follow the paper's notation (T, T_e, K, K_f, F_max, ...)
"""Muscle fitness (fatigue/recovery) model of Riener et al. 1998, as used in the paper."""

import math

import numpy as np
from numpy.typing import ArrayLike

from hapc_drake.laws.jit import jit


def frequency_factor(f_hz: ArrayLike, beta: ArrayLike) -> np.ndarray:
    """ρ(f) = 1 − β + β(f/100)², the stimulation-frequency scaling of fatigue.

    Raises ValueError for f >= 100 Hz, where the model is not valid.
    """
    f = np.asarray(f_hz, dtype=float)
    if np.any(f >= 100.0):
        raise ValueError(f"fatigue model valid only for f < 100 Hz, got {f_hz}")
    b = np.asarray(beta, dtype=float)
    return (1.0 - b + b * (f / 100.0) ** 2)[()]


def fitness_rate(
    mu: ArrayLike,
    a_f: ArrayLike,
    mu_min: ArrayLike,
    T_fat: ArrayLike,
    T_rec: ArrayLike,
    rho: ArrayLike,
) -> np.ndarray:
    """μ̇ = (μ_min − μ)·ρ·a_f/T_fat + (1 − μ)(1 − ρ·a_f)/T_rec.

    Fatigue pulls μ towards μ_min while stimulated; recovery pulls it back to 1.
    """
    mu = np.asarray(mu, dtype=float)
    load = np.asarray(rho, dtype=float) * np.asarray(a_f, dtype=float)
    fat = (np.asarray(mu_min, dtype=float) - mu) * load / np.asarray(T_fat, dtype=float)
    rec = (1.0 - mu) * (1.0 - load) / np.asarray(T_rec, dtype=float)
    return (fat + rec)[()]


@jit
def fitness_step(mu: float, a: float, mu_min: float, T_fat: float, T_rec: float, rho: float,
                 dt: float) -> float:
    """Advance μ by dt exactly, holding a_f = a·μ (start-of-step μ) constant.

    With a_f fixed the ODE is linear, μ̇ = −λμ + c, so μ⁺ = μ∞ + (μ − μ∞)·e^{−λ·dt}.
    """
    load = rho * a * mu
    lam = load / T_fat + (1.0 - load) / T_rec
    mu_inf = (mu_min * load / T_fat + (1.0 - load) / T_rec) / lam
    mu_new = mu_inf + (mu - mu_inf) * math.exp(-lam * dt)
    return min(max(mu_new, mu_min), 1.0)


def steady_state_fitness(
    a: ArrayLike,
    mu_min: ArrayLike,
    T_fat: ArrayLike,
    T_rec: ArrayLike,
    rho: ArrayLike,
) -> np.ndarray:
    """The μ in [μ_min, 1] with μ̇ = 0 under constant activation a (a_f = a·μ).

    μ̇ = 0 is the quadratic A2·μ² + A1·μ + A0 = 0; solved with the cancellation-free formula.
    """
    alpha = np.asarray(rho, dtype=float) * np.asarray(a, dtype=float)
    mu_min = np.asarray(mu_min, dtype=float)
    inv_fat = 1.0 / np.asarray(T_fat, dtype=float)
    inv_rec = 1.0 / np.asarray(T_rec, dtype=float)
    A2 = alpha * (inv_rec - inv_fat)
    A1 = alpha * mu_min * inv_fat - (1.0 + alpha) * inv_rec
    A0 = inv_rec + 0.0 * A2
    disc = np.sqrt(np.maximum(A1 * A1 - 4.0 * A2 * A0, 0.0))
    q = -0.5 * (A1 + np.where(A1 >= 0.0, disc, -disc))
    with np.errstate(divide="ignore", invalid="ignore"):
        root_a = A0 / q
        root_b = np.where(A2 != 0.0, q / np.where(A2 != 0.0, A2, 1.0), np.inf)
    tol = 1e-9
    in_range = (root_a >= mu_min - tol) & (root_a <= 1.0 + tol)
    return np.clip(np.where(in_range, root_a, root_b), mu_min, 1.0)[()]
