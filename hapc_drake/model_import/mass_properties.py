"""Rigid-body mass properties as plain values, and the lumping of bodies welded together into one
(the foot: talus, calcn and toes held at zero ankle, subtalar and mtp angles)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class MassProperties:
    """A body's mass (kg), centre of mass (m, in its frame) and inertia about that centre (kg·m²,
    its frame's axes) as OpenSim orders it: Ixx, Iyy, Izz, Ixy, Ixz, Iyz."""

    mass_kg: float
    com_m: np.ndarray
    inertia_kg_m2: np.ndarray

    def inertia_matrix(self) -> np.ndarray:
        """The 3×3 inertia tensor about the centre of mass."""
        xx, yy, zz, xy, xz, yz = self.inertia_kg_m2
        return np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])


def inertia_vector(matrix: np.ndarray) -> np.ndarray:
    """A symmetric 3×3 inertia tensor as Ixx, Iyy, Izz, Ixy, Ixz, Iyz."""
    return np.array([matrix[0, 0], matrix[1, 1], matrix[2, 2], matrix[0, 1], matrix[0, 2],
                     matrix[1, 2]])


def lump(parts: list[tuple[MassProperties, np.ndarray, np.ndarray]]) -> MassProperties:
    """One body's mass properties for `parts` welded together, each given with its frame's
    rotation R (3×3) and origin p (m) in the common frame: the total mass, the mass-weighted
    centre, and the inertias rotated into the common frame and moved to that centre
    (parallel-axis theorem)."""
    masses = np.array([m.mass_kg for m, _, _ in parts])
    coms = np.array([p + R @ m.com_m for m, R, p in parts])
    mass = float(masses.sum())
    com = masses @ coms / mass
    inertia = np.zeros((3, 3))
    for (m, R, _), c in zip(parts, coms, strict=True):
        d = c - com
        inertia += R @ m.inertia_matrix() @ R.T + m.mass_kg * (d @ d * np.eye(3) - np.outer(d, d))
    return MassProperties(mass, com, inertia_vector(inertia))
