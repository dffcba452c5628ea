# ruff: noqa: N803, N806 - names follow the paper's notation (T, T_e, K, K_f, F_max, ...)
"""Exoskeleton impedance law τ = K·Δq + B·Δq̇ with B = c_cr·√K (critical damping), and the two
readings of Δq̇: from the measured joint velocity, or the sampled difference of Δq."""

import math

import numpy as np
from numpy.typing import ArrayLike

from hapc_drake.laws.dead_zone import dead_zone, dead_zone_rate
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
def measured_error_rates(err: np.ndarray, band: np.ndarray, tangent: np.ndarray,
                         velocity: np.ndarray, rate: np.ndarray) -> None:
    """Δq̇_e per joint from the measured joint velocity q̇ (rad/s) into `rate`: per leg (joints
    2·leg, 2·leg + 1) ε̇ = t̂·(t̂ᵀq̇) − q̇ = −(I − t̂t̂ᵀ)q̇, t̂ the unit tangent of the path where
    the reference point is, so the reference moves along the path at the speed of the joints'
    projection on it; 0 inside the band (the dead zone's rate).

    Motion along the path is not damped (no timing imposed), and a jump of the closest point
    between branches injects no damping: ε̇ does not see it.
    """
    for leg in range(err.shape[0] // 2):
        h, k = 2 * leg, 2 * leg + 1
        along = tangent[h] * velocity[h] + tangent[k] * velocity[k]
        rate[h] = dead_zone_rate(err[h], band[h], tangent[h] * along - velocity[h])
        rate[k] = dead_zone_rate(err[k], band[k], tangent[k] * along - velocity[k])


@jit
def sampled_error_rates(err: np.ndarray, band: np.ndarray, dt: float, alpha: float,
                        dq_prev: np.ndarray, rate: np.ndarray) -> None:
    """Δq̇_e per joint as the backward difference of Δq_e = dead-zone(ε, band) over one tick
    (dt, s), low-passed (first order, factor alpha): what a controller with positions alone
    computes. A jump of ε (the closest point changing branch) becomes an impulse of it.
    dq_prev (the previous Δq_e) and rate (the filtered Δq̇_e) are updated in place."""
    for j in range(err.shape[0]):
        dq = dead_zone(err[j], band[j])
        rate[j] += alpha * ((dq - dq_prev[j]) / dt - rate[j])
        dq_prev[j] = dq


@jit
def exo_torques(err: np.ndarray, rate: np.ndarray, band: np.ndarray, K: np.ndarray,
                K_index: np.ndarray, c_cr: np.ndarray, limit: float, dq_out: np.ndarray,
                tau_out: np.ndarray) -> None:
    """Per joint j: Δq_e = dead-zone(ε, band) and τ = PD on Δq_e and its rate Δq̇_e (`rate`,
    rad/s) with stiffness K[K_index[j]] (the joint's current phase; paper eqs. 14–15)."""
    for j in range(err.shape[0]):
        dq = dead_zone(err[j], band[j])
        dq_out[j] = dq
        tau_out[j] = pd_torque(K[K_index[j]], c_cr[j], dq, rate[j], limit)
