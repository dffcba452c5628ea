# ruff: noqa: N803, N806 - names follow the paper's notation (T, T_e, K, K_f, F_max, ...)
"""Exoskeleton impedance law τ = K·Δq + B·Δq̇ with B = c_cr·√K (critical damping)."""

import math

import numpy as np
from numpy.typing import ArrayLike

from hapc_drake.laws.dead_zone import dead_zone
from hapc_drake.laws.jit import jit


def critical_damping_coefficient(inertia: ArrayLike) -> np.ndarray:
    """c_cr = 2·√I, so B = c_cr·√K = 2√(I·K) critically damps inertia I on stiffness K.

    Lets the ILC change K without re-tuning the damping.
    """
    return (2.0 * np.sqrt(np.asarray(inertia, dtype=float)))[()]


@jit
def pd_torque(K: float, c_cr: float, dq: float, dq_rate: float, limit: float) -> float:
    """Joint torque τ = K·Δq + c_cr·√K·Δq̇, clipped to ±limit (motor command clamp)."""
    tau = K * dq + c_cr * math.sqrt(max(K, 0.0)) * dq_rate
    return min(max(tau, -limit), limit)


@jit
def exo_torques(err: np.ndarray, band: np.ndarray, K: np.ndarray, K_index: np.ndarray,
                c_cr: np.ndarray, limit: float, dt: float, alpha: float, dq_prev: np.ndarray,
                rate: np.ndarray, dq_out: np.ndarray, tau_out: np.ndarray) -> None:
    """Per joint j: Δq_e = dead-zone(ε, band) and τ = PD on Δq_e with stiffness K[K_index[j]]
    (the joint's current phase; paper eqs. 14–15).

    Δq̇_e is the backward difference of Δq_e over one tick, low-passed (first order, factor
    alpha), as a sampled controller on the rig computes it; dq_prev (the previous Δq_e) and
    rate (the filtered Δq̇_e) are updated in place.
    """
    for j in range(err.shape[0]):
        dq = dead_zone(err[j], band[j])
        rate[j] += alpha * ((dq - dq_prev[j]) / dt - rate[j])
        dq_prev[j] = dq
        dq_out[j] = dq
        tau_out[j] = pd_torque(K[K_index[j]], c_cr[j], dq, rate[j], limit)
