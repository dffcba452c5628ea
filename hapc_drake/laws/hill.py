# ruff: noqa: N803, N806 - names follow the paper's notation (T, T_e, K, K_f, F_max, ...)
"""Hill-type muscle with a rigid tendon and smooth Millard-2012-like characteristic curves.

The curves are our own C1 constructions through the default characteristic points of
Millard et al. (2013) / OpenSim's Millard2012EquilibriumMuscle; they approximate, but are
not, Millard's quintic Bézier curves:

* active force-length: piecewise cubic Hermite through (0.4441, 0, slope 0),
  (0.73, 0.8104, slope 0.8616), (1.0, 1, slope 0), (1.8123, 0, slope 0). The point at the
  0.73 transition lies on Millard's shallow ascending line of slope 0.8616 that ends at the
  plateau start (0.95, 1). Every piece is monotone, so values stay in [0, 1].
* force-velocity: Hill's hyperbola (1 + v)/(1 − 4v) for shortening (curvature 0.25, which
  gives Millard's isometric slope 5) and its mirror 1.4 − 0.4(1 − v)/(1 + 11.5v) for
  lengthening (slope 5 at 0, exactly 1.4 at v = 1); C1 at v = 0, constant beyond ±1.

Passive fibre force is not modelled: the stimulated muscles add only their active force, so
the simulated body's passive properties do not depend on which muscles are stimulated.
"""

import numpy as np
from numpy.typing import ArrayLike

from hapc_drake.laws.jit import jit

L_MIN_ACTIVE = 0.4441
L_TRANSITION = 0.73
L_MAX_ACTIVE = 1.8123
SHALLOW_SLOPE = 0.8616
PLATEAU_START = 0.95
FV_MAX_ECCENTRIC = 1.4
FV_ISOMETRIC_SLOPE = 5.0
MIN_NORM_FIBRE_LENGTH = 0.01  # guard: fibres never shorter than 1 % of l_opt

_FL_X = np.array([L_MIN_ACTIVE, L_TRANSITION, 1.0, L_MAX_ACTIVE])
_FL_Y = np.array([0.0, 1.0 - SHALLOW_SLOPE * (PLATEAU_START - L_TRANSITION), 1.0, 0.0])
_FL_M = np.array([0.0, SHALLOW_SLOPE, 0.0, 0.0])

# Concentric Hill hyperbola (1 + v)/(1 − v/κ): slope 1 + 1/κ at 0.
_KAPPA = 1.0 / (FV_ISOMETRIC_SLOPE - 1.0)
# Eccentric mirror 1.4 − 0.4(1 − v)/(1 + c v): slope 0.4(1 + c) at 0.
_ECC_C = FV_ISOMETRIC_SLOPE / (FV_MAX_ECCENTRIC - 1.0) - 1.0


def _hermite(x: np.ndarray, xk: np.ndarray, yk: np.ndarray, mk: np.ndarray) -> np.ndarray:
    """Piecewise cubic Hermite interpolant through (xk, yk) with slopes mk; 0 outside."""
    i = np.clip(np.searchsorted(xk, x, side="right") - 1, 0, len(xk) - 2)
    h = xk[i + 1] - xk[i]
    t = (x - xk[i]) / h
    t2, t3 = t * t, t * t * t
    y = (
        (2 * t3 - 3 * t2 + 1) * yk[i]
        + (t3 - 2 * t2 + t) * h * mk[i]
        + (-2 * t3 + 3 * t2) * yk[i + 1]
        + (t3 - t2) * h * mk[i + 1]
    )
    return np.where((x <= xk[0]) | (x >= xk[-1]), 0.0, y)


def active_force_length(l_norm: ArrayLike) -> np.ndarray:
    """Active force-length multiplier f_L(l/l_opt): 1 at 1.0, 0 outside (0.4441, 1.8123).

    C1 cubic-Hermite approximation of Millard's default curve (see module docstring).
    """
    x = np.asarray(l_norm, dtype=float)
    return np.clip(_hermite(x, _FL_X, _FL_Y, _FL_M), 0.0, 1.0)[()]


@jit
def force_velocity(v_norm: float) -> float:
    """Force-velocity multiplier f_V(v), v = fibre velocity/(v_max·l_opt), shortening < 0.

    0 at v = −1, 1 at 0 with slope 5, 1.4 at v = +1; monotonic, constant beyond ±1.
    """
    v = min(max(v_norm, -1.0), 1.0)
    if v < 0.0:
        return (1.0 + v) / (1.0 - v / _KAPPA)
    return FV_MAX_ECCENTRIC - (FV_MAX_ECCENTRIC - 1.0) * (1.0 - v) / (1.0 + _ECC_C * v)


def fibre_state(
    mtu_length: ArrayLike,
    mtu_velocity: ArrayLike,
    tendon_slack: ArrayLike,
    l_opt: ArrayLike,
    pennation_opt: ArrayLike,
    v_max: ArrayLike,
) -> tuple[np.ndarray, np.ndarray]:
    """Normalised fibre length and velocity for a rigid tendon, constant-thickness pennation.

    l·cos α = L_mtu − l_ts and l·sin α = l_opt·sin α_opt; v_max is in l_opt per second.
    The along-tendon length is floored at 1 % of l_opt so lengths stay physical.
    """
    l_opt = np.asarray(l_opt, dtype=float)
    height = l_opt * np.sin(np.asarray(pennation_opt, dtype=float))
    along = np.asarray(mtu_length, dtype=float) - np.asarray(tendon_slack, dtype=float)
    floored = along < MIN_NORM_FIBRE_LENGTH * l_opt
    along = np.maximum(along, MIN_NORM_FIBRE_LENGTH * l_opt)
    length = np.sqrt(along * along + height * height)
    cos_alpha = along / length
    velocity = np.where(floored, 0.0, cos_alpha * np.asarray(mtu_velocity, dtype=float))
    return (length / l_opt)[()], (velocity / (np.asarray(v_max, dtype=float) * l_opt))[()]


def pennation_cosine(l_norm: ArrayLike, pennation_opt: ArrayLike) -> np.ndarray:
    """cos α for the constant-thickness pennation model at normalised fibre length l_norm.

    Companion of `fibre_state`: the fibre force's component along the tendon is F·cos α.
    """
    l_norm = np.maximum(np.asarray(l_norm, dtype=float), MIN_NORM_FIBRE_LENGTH)
    sin_alpha = np.clip(np.sin(np.asarray(pennation_opt, dtype=float)) / l_norm, 0.0, 1.0)
    return np.sqrt(1.0 - sin_alpha * sin_alpha)[()]
