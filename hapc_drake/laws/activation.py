# ruff: noqa: N803, N806 - names follow the paper's notation (T, T_e, K, K_f, F_max, ...)
"""Muscle excitation and activation dynamics k1·ä + k2·ȧ + a = e (paper, Gföhler 2004)."""

import numpy as np
from numpy.typing import ArrayLike

from hapc_drake.laws.jit import jit

_SERIES_LIMIT = 1e-3  # |x| below which sinh(x)/x is evaluated by its series


@jit
def excitation(pulse_width: float, u_thr: float, u_sat: float) -> float:
    """Normalised excitation e in [0, 1] from a pulse width in µs (paper eq. 7).

    Exactly 0 at or below threshold, so a 0 µs (off) channel gives no activation.
    """
    if pulse_width <= u_thr:
        return 0.0
    return min((pulse_width - u_thr) / (u_sat - u_thr), 1.0)


def excitations(pulse_width: np.ndarray, u_thr: ArrayLike, u_sat: ArrayLike) -> np.ndarray:
    """`excitation` over arrays (e.g. ticks × channels, thresholds per channel), for the
    result files and the animation."""
    return np.clip((np.asarray(pulse_width) - u_thr) / (np.asarray(u_sat) - u_thr), 0.0, 1.0)


def _sinhc(x: np.ndarray) -> np.ndarray:
    """sinh(x)/x, accurate near 0."""
    small = np.abs(x) < _SERIES_LIMIT
    safe = np.where(small, 1.0, x)
    x2 = x * x
    return np.where(small, 1.0 + x2 / 6.0 + x2 * x2 / 120.0, np.sinh(safe) / safe)


def step_matrices(T: ArrayLike, T_e: ArrayLike, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretisation x⁺ = Ad·x + Bd·e for x = [a, ȧ].

    Closed-form 2×2 exponential (poles −1/T, −1/T_e); T_e = 0 gives the first-order law.
    Shapes: Ad (..., 2, 2), Bd (..., 2) for broadcast T, T_e.
    """
    T, T_e = np.broadcast_arrays(np.asarray(T, dtype=float), np.asarray(T_e, dtype=float))
    if np.any(T <= 0.0) or np.any(T_e < 0.0):
        raise ValueError("need T > 0 and T_e >= 0")
    first = T_e == 0.0
    Te = np.where(first, 1.0, T_e)  # placeholder, masked out below
    # e^{A dt} = f0·I + f1·A, with A = [[0, 1], [-1/k1, -k2/k1]].
    p1, p2 = -1.0 / Te, -1.0 / T
    mid, half = 0.5 * (p1 + p2), 0.5 * (p1 - p2)
    x = half * dt
    big = np.abs(x) >= _SERIES_LIMIT
    denom = np.where(big, p1 - p2, 1.0)
    f1_direct = (np.exp(p1 * dt) - np.exp(p2 * dt)) / denom
    f1_series = dt * np.exp(mid * dt) * _sinhc(np.where(big, 0.0, x))
    f1 = np.where(big, f1_direct, f1_series)
    f0 = np.exp(p2 * dt) - p2 * f1
    k1, k2 = Te * T, Te + T
    E = np.exp(-dt / T)
    ad = np.empty(T.shape + (2, 2))
    ad[..., 0, 0] = np.where(first, E, f0)
    ad[..., 0, 1] = np.where(first, 0.0, f1)
    ad[..., 1, 0] = np.where(first, -E / T, -f1 / k1)
    ad[..., 1, 1] = np.where(first, 0.0, f0 - f1 * k2 / k1)
    # Steady state for constant e is x = [e, 0], so Bd = (I − Ad)·[1, 0].
    bd = np.stack([1.0 - ad[..., 0, 0], -ad[..., 1, 0]], axis=-1)
    return ad, bd


@jit
def activation_step(a: float, adot: float, e: float, coef: np.ndarray) -> tuple[float, float]:
    """One ZOH step of one muscle; coef (2, 6) = [fall, rise] × [a00, a01, a10, a11, b0, b1].
    T_rise applies while e > a, T_fall otherwise; a stays in [0, 1]."""
    c = coef[1] if e > a else coef[0]
    a_new = c[0] * a + c[1] * adot + c[4] * e
    adot_new = c[2] * a + c[3] * adot + c[5] * e
    return min(max(a_new, 0.0), 1.0), adot_new


@jit
def activation_steps(a: np.ndarray, adot: np.ndarray, e: np.ndarray, coef: np.ndarray,
                     a_out: np.ndarray, adot_out: np.ndarray) -> None:
    """`activation_step` for every muscle; coef has shape (k, 2, 6)."""
    for m in range(a.shape[0]):
        a_out[m], adot_out[m] = activation_step(a[m], adot[m], e[m], coef[m])


class ActivationModel:
    """Per-muscle activation integrator with precomputed rise/fall ZOH matrices."""

    def __init__(self, T_rise: ArrayLike, T_fall: ArrayLike, T_e: ArrayLike, dt: float) -> None:
        """Precompute (k, 2, 2) and (k, 2) matrices for the rise and fall time constants."""
        T_rise, T_fall, T_e = np.broadcast_arrays(
            np.atleast_1d(np.asarray(T_rise, dtype=float)),
            np.atleast_1d(np.asarray(T_fall, dtype=float)),
            np.atleast_1d(np.asarray(T_e, dtype=float)),
        )
        self.dt = float(dt)
        self.Ad_rise, self.Bd_rise = step_matrices(T_rise, T_e, self.dt)
        self.Ad_fall, self.Bd_fall = step_matrices(T_fall, T_e, self.dt)

        def flat(ad: np.ndarray, bd: np.ndarray) -> np.ndarray:
            return np.stack([ad[..., 0, 0], ad[..., 0, 1], ad[..., 1, 0], ad[..., 1, 1],
                             bd[..., 0], bd[..., 1]], axis=-1)

        # (k, 2, 6): per muscle, [fall, rise] coefficient sets for `activation_step`.
        self.coef = np.ascontiguousarray(np.stack(
            [flat(self.Ad_fall, self.Bd_fall), flat(self.Ad_rise, self.Bd_rise)], axis=1))

    def step(self, a: ArrayLike, adot: ArrayLike, e: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """Advance (a, ȧ) by dt with constant excitation e; T_rise where e > a else T_fall."""
        a = np.ascontiguousarray(a, dtype=float)
        a_out, adot_out = np.empty_like(a), np.empty_like(a)
        activation_steps(a, np.ascontiguousarray(adot, dtype=float),
                         np.ascontiguousarray(e, dtype=float), self.coef, a_out, adot_out)
        return a_out, adot_out
