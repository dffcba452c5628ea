"""Closest point on a closed piecewise-linear joint-space path and its progress s."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from hapc_drake.laws.jit import jit

_TINY = 1e-300


@dataclass(frozen=True)
class Projection:
    """Closest point on the path, its progress s in [0, 1), segment, unit tangent, distance."""

    point: np.ndarray
    s: float
    segment: int
    tangent: np.ndarray
    distance: float


@jit
def nearest_segment(x: np.ndarray, y: np.ndarray, dx: np.ndarray, dy: np.ndarray,
                    inv_len_sq: np.ndarray, lo: int, hi: int, q0: float, q1: float
                    ) -> tuple[int, float, float]:
    """Among segments lo…hi−1 (start x, y; direction dx, dy), the one nearest to (q0, q1):
    its index, the foot point's fraction t in [0, 1] along it and the squared distance."""
    best, best_t, best_d = lo, 0.0, np.inf
    for i in range(lo, hi):
        rx, ry = q0 - x[i], q1 - y[i]
        t = min(max((rx * dx[i] + ry * dy[i]) * inv_len_sq[i], 0.0), 1.0)
        gx, gy = rx - t * dx[i], ry - t * dy[i]
        d = gx * gx + gy * gy
        if d < best_d:
            best, best_t, best_d = i, t, d
    return best, best_t, best_d


class PathProjector:
    """A closed path prepared for fast projection: per-segment arrays padded by wrapping so
    a search window is a contiguous slice (no gather), which keeps a 100 Hz tick cheap."""

    def __init__(self, points: ArrayLike, window: int = 8, back: int = 7):
        pts = np.asarray(points, dtype=float)
        if pts.ndim != 2 or pts.shape[0] < 2:
            raise ValueError("a path needs at least 2 points of (hip, knee)")
        self.points, self.n = pts, pts.shape[0]
        self.window, self.back = window, back
        self.windowed = window + back + 1 < self.n
        delta = np.roll(pts, -1, axis=0) - pts
        len_sq = np.einsum("ij,ij->i", delta, delta)
        self.zero_length = len_sq <= _TINY
        inv_len_sq = 1.0 / np.maximum(len_sq, _TINY)
        order = np.arange(-back, self.n + window + 1) % self.n  # padded segment numbers
        self._seg = order
        self._x, self._y = pts[order, 0], pts[order, 1]
        self._dx, self._dy = delta[order, 0], delta[order, 1]
        self._inv = inv_len_sq[order]

    def project_one(self, q0: float, q1: float, previous: int) -> tuple[float, ...]:
        """(point_hip, point_knee, s, segment, tangent_hip, tangent_knee, distance) for one
        leg; previous < 0 (or a window wider than the path) searches the whole path."""
        if previous < 0 or not self.windowed:
            lo, hi = self.back, self.back + self.n
        else:
            lo, hi = previous, previous + self.back + self.window + 1
        b, tb, dist_sq = nearest_segment(self._x, self._y, self._dx, self._dy, self._inv,
                                         lo, hi, q0, q1)
        seg = int(self._seg[b])
        dxb, dyb = self._dx[b], self._dy[b]
        norm = math.sqrt(dxb * dxb + dyb * dyb)
        tx, ty = (dxb / norm, dyb / norm) if norm > 0.0 else (0.0, 0.0)
        s = ((seg + tb) / self.n) % 1.0
        return (self._x[b] + tb * dxb, self._y[b] + tb * dyb, s, seg, tx, ty,
                math.sqrt(dist_sq))


def advance_anchor(anchor: int, segment: int, n: int) -> int:
    """The furthest segment reached: `segment` if it lies ahead of `anchor` (within half the
    path, modulo n), else `anchor` (also when there is no anchor yet, anchor < 0)."""
    if anchor < 0:
        return segment
    return segment if 0 < (segment - anchor) % n < n // 2 else anchor


def closest_point(
    points: ArrayLike,
    q: ArrayLike,
    previous_segment: int | None = None,
    window: int = 8,
    back: int | None = None,
) -> Projection:
    """Project q onto the closed path's segments and return the nearest foot point.

    With previous_segment, only segments previous-back … previous+window (mod N) are
    searched (back defaults to window − 1), so the reference cannot jump where the curve comes
    close to itself; a small `back` lets the patient go slightly backwards but not skip back
    a whole branch.
    """
    back = window - 1 if back is None else back
    projector = PathProjector(points, window, back)
    q = np.asarray(q, dtype=float)
    prev = -1 if previous_segment is None else int(previous_segment)
    p0, p1, s, seg, t0, t1, dist = projector.project_one(float(q[0]), float(q[1]), prev)
    return Projection(point=np.array([p0, p1]), s=s, segment=seg, tangent=np.array([t0, t1]),
                      distance=dist)
