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


@jit
def project(x: np.ndarray, y: np.ndarray, dx: np.ndarray, dy: np.ndarray,
            inv_len_sq: np.ndarray, segment_of: np.ndarray, n: int, back: int, window: int,
            anchor: int, q0: float, q1: float) -> tuple[float, float, float, int, int, float]:
    """Closest point to (q0, q1) on the padded segment arrays, searching `back` segments
    behind and `window` ahead of `anchor` (the whole path when anchor < 0 or the window
    covers it): (point hip, point knee, progress s, segment, padded index, squared distance)."""
    if anchor < 0 or window + back + 1 >= n:
        lo, hi = back, back + n
    else:
        lo, hi = anchor, anchor + back + window + 1  # padded index of anchor − back is anchor
    b, t, dist_sq = nearest_segment(x, y, dx, dy, inv_len_sq, lo, hi, q0, q1)
    seg = segment_of[b]
    return x[b] + t * dx[b], y[b] + t * dy[b], ((seg + t) / n) % 1.0, seg, b, dist_sq


class PathProjector:
    """A closed path prepared for fast projection: per-segment arrays padded by wrapping so
    a search window is a contiguous range (no gather), which keeps a 100 Hz tick cheap."""

    def __init__(self, points: ArrayLike, window: int = 8, back: int = 7):
        pts = np.asarray(points, dtype=float)
        if pts.ndim != 2 or pts.shape[0] < 2:
            raise ValueError("a path needs at least 2 points of (hip, knee)")
        self.points, self.n = pts, pts.shape[0]
        self.window, self.back = window, back
        delta = np.roll(pts, -1, axis=0) - pts
        len_sq = np.einsum("ij,ij->i", delta, delta)
        inv_len_sq = 1.0 / np.maximum(len_sq, _TINY)
        order = np.arange(-back, self.n + window + 1) % self.n  # padded segment numbers
        self._arrays = (pts[order, 0].copy(), pts[order, 1].copy(), delta[order, 0].copy(),
                        delta[order, 1].copy(), inv_len_sq[order], order)

    def project_one(self, q0: float, q1: float, anchor: int) -> tuple[float, ...]:
        """(point_hip, point_knee, s, segment, tangent_hip, tangent_knee, distance) for one
        leg; anchor < 0 (or a window wider than the path) searches the whole path."""
        p0, p1, s, seg, b, dist_sq = project(*self._arrays, self.n, self.back, self.window,
                                             anchor, q0, q1)
        dxb, dyb = self._arrays[2][b], self._arrays[3][b]
        norm = math.sqrt(dxb * dxb + dyb * dyb)
        tx, ty = (dxb / norm, dyb / norm) if norm > 0.0 else (0.0, 0.0)
        return p0, p1, s, seg, tx, ty, math.sqrt(dist_sq)

    def track(self, q: np.ndarray, anchors: np.ndarray, ref: np.ndarray, err: np.ndarray,
              progress: np.ndarray, segment: np.ndarray) -> None:
        """Both legs at once (q = [hip, knee] per leg): reference points, errors ε = q_ref − q,
        progress s and segments, written into the given arrays."""
        track_legs(q, anchors, *self._arrays, self.n, self.back, self.window, ref, err,
                   progress, segment)


@jit
def track_legs(q, anchors, x, y, dx, dy, inv_len_sq, segment_of, n, back, window, ref, err,
               progress, segment) -> None:
    """`project` for each leg (joints 2·leg, 2·leg + 1) into the output arrays."""
    for leg in range(anchors.shape[0]):
        h, k = 2 * leg, 2 * leg + 1
        p0, p1, s, seg, _, _ = project(x, y, dx, dy, inv_len_sq, segment_of, n, back, window,
                                       int(anchors[leg]), q[h], q[k])
        ref[h], ref[k] = p0, p1
        err[h], err[k] = p0 - q[h], p1 - q[k]
        progress[leg], segment[leg] = s, seg


@jit
def advance_anchor(anchor: int, segment: int, n: int) -> int:
    """The furthest segment reached: `segment` if it lies ahead of `anchor` (within half the
    path, modulo n), else `anchor` (also when there is no anchor yet, anchor < 0)."""
    if anchor < 0:
        return segment
    return segment if 0 < (segment - anchor) % n < n // 2 else anchor


@jit
def advance_anchors(anchors: np.ndarray, segments: np.ndarray, n: int) -> None:
    """`advance_anchor` for every leg: anchors (float array) updated in place."""
    for leg in range(anchors.shape[0]):
        anchors[leg] = advance_anchor(int(anchors[leg]), int(segments[leg]), n)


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
