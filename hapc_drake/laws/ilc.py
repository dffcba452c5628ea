# ruff: noqa: N803, N806 - names follow the paper's notation (T, T_e, K, K_f, F_max, ...)
"""Per-phase iterative learning laws for the FES gain γ and the exoskeleton stiffness K."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike


def phase_rms(sum_sq: ArrayLike, count: ArrayLike, normaliser: ArrayLike) -> np.ndarray:
    """Normalised RMS of one phase's samples: sqrt(sum_sq/count)/normaliser, 0 if no samples.

    Feeds the ILC updates at the end of each gait cycle.
    """
    sum_sq = np.asarray(sum_sq, dtype=float)
    count = np.asarray(count, dtype=float)
    has = count > 0
    mean_sq = np.divide(sum_sq, count, out=np.zeros(np.broadcast(sum_sq, count).shape), where=has)
    return np.where(has, np.sqrt(mean_sq) / np.asarray(normaliser, dtype=float), 0.0)[()]


def update_gain(gamma: ArrayLike, rms: ArrayLike, phi: ArrayLike) -> np.ndarray:
    """FES gain update γ ← clip(φ·γ + (1 − φ)·rms, 0, 1).

    Stimulation shrinks as the patient's phase error drops.
    """
    phi = np.asarray(phi, dtype=float)
    new = phi * np.asarray(gamma, dtype=float) + (1.0 - phi) * np.asarray(rms, dtype=float)
    return np.clip(new, 0.0, 1.0)[()]


def update_stiffness(K: ArrayLike, rms: ArrayLike, phi: ArrayLike, K0: ArrayLike) -> np.ndarray:
    """Exoskeleton stiffness update K ← φ·K + (1 − φ)·K0·rms, kept ≥ 0 (no upper clip).

    Assistance relaxes as the phase error drops and grows when it rises.
    """
    phi = np.asarray(phi, dtype=float)
    new = phi * np.asarray(K, dtype=float) + (1.0 - phi) * np.asarray(K0, dtype=float) * np.asarray(
        rms, dtype=float
    )
    return np.maximum(new, 0.0)[()]
