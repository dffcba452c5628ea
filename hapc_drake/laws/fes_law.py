# ruff: noqa: N803, N806 - names follow the paper's notation (T, T_e, K, K_f, F_max, ...)
"""FES controller law, paper eqs. (4)-(5): u_f = μ·γ·K_f·Δq̄_f above threshold."""

import numpy as np
from numpy.typing import ArrayLike

from hapc_drake.laws.jit import jit


def fes_gain(u_thr: ArrayLike, u_sat: ArrayLike, r0: ArrayLike) -> np.ndarray:
    """K_f = (u_sat − u_thr)/(2·r0) in µs/rad.

    An error of 2·r0 beyond the band drives a fresh muscle from threshold to saturation.
    """
    thr = np.asarray(u_thr, dtype=float)
    return ((np.asarray(u_sat, dtype=float) - thr) / (2.0 * np.asarray(r0, dtype=float)))[()]


@jit
def pulse_width(dq_bar: float, mu: float, gamma: float, K_f: float, u_thr: float,
                u_sat: float, cap: float) -> float:
    """Channel pulse width in µs: u_thr + μ·γ·K_f·Δq̄ clamped to min(u_sat, cap), else 0.

    Only a positive muscle error with a positive u_f switches the channel on.
    """
    u_f = mu * gamma * K_f * dq_bar
    if dq_bar <= 0.0 or u_f <= 0.0:
        return 0.0
    return min(u_thr + u_f, u_sat, cap)


@jit
def stimulate(dq_f: np.ndarray, joint: np.ndarray, direction: np.ndarray, mu: np.ndarray,
              gamma: np.ndarray, gamma_index: np.ndarray, K_f: np.ndarray, u_thr: np.ndarray,
              u_sat: np.ndarray, cap: np.ndarray, out: np.ndarray) -> None:
    """Pulse widths of all channels into `out`: each muscle gets its joint's dead-zoned error
    signed by its direction (Δq̄_f), so one muscle of an antagonist pair is active; muscle m
    uses γ[gamma_index[m]] (the γ of its leg's current phase)."""
    for m in range(joint.shape[0]):
        out[m] = pulse_width(direction[m] * dq_f[joint[m]], mu[m], gamma[gamma_index[m]],
                             K_f[m], u_thr[m], u_sat[m], cap[m])


@jit
def fes_band_radius(r0: float, mu: np.ndarray, r_db: float) -> float:
    """Adaptive FES band r_fesb = max(r⁰_fesb·mean(μ), r_db) (paper eq. 19): tired muscles
    hand over to the robot earlier, but the band never shrinks inside the dead band, where the
    robot would act before FES (the paper's order is patient, FES, robot; it is silent on
    mean μ < r_db/r⁰_fesb). No channel: r⁰_fesb."""
    if mu.shape[0] == 0:
        return max(r0, r_db)
    return max(r0 * mu.sum() / mu.shape[0], r_db)
