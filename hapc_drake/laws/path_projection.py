"""The closest point of a closed piecewise-linear joint-space path (paper eq. 1) and its
progress s, searched over the whole path; near-ties between branches go to the branch
continuous with the previous reference point."""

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
def progress_gap(s: float, s_prev: float) -> float:
    """Distance between two progress values around the closed path, in [0, 0.5]."""
    return abs((s - s_prev + 0.5) % 1.0 - 0.5)


@jit
def segment_feet(x: np.ndarray, y: np.ndarray, dx: np.ndarray, dy: np.ndarray,
                 inv_len_sq: np.ndarray, q0: float, q1: float, t: np.ndarray,
                 d: np.ndarray) -> int:
    """For every segment i (start x, y; direction dx, dy): the foot point's fraction t[i] in
    [0, 1] and its squared distance d[i] to (q0, q1). Returns the nearest segment."""
    best = 0
    for i in range(x.shape[0]):
        rx, ry = q0 - x[i], q1 - y[i]
        ti = min(max((rx * dx[i] + ry * dy[i]) * inv_len_sq[i], 0.0), 1.0)
        gx, gy = rx - ti * dx[i], ry - ti * dy[i]
        t[i], d[i] = ti, gx * gx + gy * gy
        if d[i] < d[best]:
            best = i
    return best


@jit
def choose_branch(t: np.ndarray, d: np.ndarray, best: int, tie: float, s_prev: float) -> int:
    """The segment to project on: `best` (the global minimum), unless another branch's
    local minimum lies within `tie` of its distance and closer in progress to `s_prev`
    (< 0: no previous point; the global minimum then)."""
    n = d.shape[0]
    if s_prev < 0.0 or tie <= 0.0:
        return best
    limit = (math.sqrt(d[best]) + tie) ** 2
    choice = best
    gap = progress_gap((best + t[best]) / n, s_prev)
    for i in range(n):
        di = d[i]
        if di <= limit and di <= d[(i - 1) % n] and di <= d[(i + 1) % n]:
            g = progress_gap((i + t[i]) / n, s_prev)
            if g < gap:
                choice, gap = i, g
    return choice


@jit
def project(x: np.ndarray, y: np.ndarray, dx: np.ndarray, dy: np.ndarray,
            inv_len_sq: np.ndarray, tie: float, s_prev: float, q0: float, q1: float,
            t: np.ndarray, d: np.ndarray) -> tuple[float, float, float, int, float]:
    """Closest point to (q0, q1) over the whole path, ties within `tie` (rad) going to the
    branch nearest `s_prev`: (point hip, point knee, progress s, segment, squared distance).
    `t` and `d` are scratch arrays of one entry per segment."""
    n = x.shape[0]
    b = choose_branch(t, d, segment_feet(x, y, dx, dy, inv_len_sq, q0, q1, t, d), tie, s_prev)
    return x[b] + t[b] * dx[b], y[b] + t[b] * dy[b], ((b + t[b]) / n) % 1.0, b, d[b]


@jit
def unit_tangent(dx: float, dy: float) -> tuple[float, float]:
    """A segment's direction (dx, dy) scaled to unit length; (0, 0) for a zero-length one."""
    norm = math.sqrt(dx * dx + dy * dy)
    if norm > 0.0:
        return dx / norm, dy / norm
    return 0.0, 0.0


class PathProjector:
    """A closed path prepared for projection: per-segment arrays and scratch space, so a
    100 Hz tick allocates nothing. `tie` (rad) is how much closer another branch must be
    before the reference leaves the branch it was on."""

    def __init__(self, points: ArrayLike, tie: float = 0.0):
        pts = np.asarray(points, dtype=float)
        if pts.ndim != 2 or pts.shape[0] < 2:
            raise ValueError("a path needs at least 2 points of (hip, knee)")
        if not (math.isfinite(tie) and tie >= 0.0):
            raise ValueError(f"the tie tolerance must be ≥ 0 rad, got {tie}")
        self.points, self.n, self.tie = pts, pts.shape[0], float(tie)
        delta = np.roll(pts, -1, axis=0) - pts
        inv_len_sq = 1.0 / np.maximum(np.einsum("ij,ij->i", delta, delta), _TINY)
        self._arrays = (pts[:, 0].copy(), pts[:, 1].copy(), delta[:, 0].copy(),
                        delta[:, 1].copy(), inv_len_sq)
        self._scratch = (np.empty(self.n), np.empty(self.n))

    def project_one(self, q0: float, q1: float, s_prev: float = -1.0) -> tuple[float, ...]:
        """(point_hip, point_knee, s, segment, tangent_hip, tangent_knee, distance) for one
        leg; s_prev < 0: no previous reference point."""
        p0, p1, s, b, dist_sq = project(*self._arrays, self.tie, s_prev, q0, q1,
                                        *self._scratch)
        tx, ty = unit_tangent(self._arrays[2][b], self._arrays[3][b])
        return p0, p1, s, b, tx, ty, math.sqrt(dist_sq)

    @property
    def kernel_arguments(self) -> tuple:
        """(x, y, dx, dy, inv_len_sq, tie, t, d): what `track_legs` takes between s_prev and
        its outputs, for compiled callers."""
        return (*self._arrays, self.tie, *self._scratch)


@jit
def track_legs(q, s_prev, x, y, dx, dy, inv_len_sq, tie, t, d, ref, err, tangent,
               progress) -> None:
    """`project` for each leg (joints 2·leg, 2·leg + 1) into the output arrays; `tangent` is
    the unit tangent of the segment the reference point lies on."""
    for leg in range(s_prev.shape[0]):
        h, k = 2 * leg, 2 * leg + 1
        p0, p1, s, b, _ = project(x, y, dx, dy, inv_len_sq, tie, s_prev[leg], q[h], q[k], t, d)
        ref[h], ref[k] = p0, p1
        err[h], err[k] = p0 - q[h], p1 - q[k]
        tangent[h], tangent[k] = unit_tangent(dx[b], dy[b])
        progress[leg] = s


def closest_point(points: ArrayLike, q: ArrayLike, previous_s: float | None = None,
                  tie: float = 0.0) -> Projection:
    """Project q onto the closed path and return the nearest foot point over the whole path;
    with `previous_s`, a branch within `tie` of the nearest that is closer in progress to it
    wins (the reference stays on its branch where the path nearly meets itself)."""
    projector = PathProjector(points, tie)
    q = np.asarray(q, dtype=float)
    prev = -1.0 if previous_s is None else float(previous_s)
    p0, p1, s, seg, t0, t1, dist = projector.project_one(float(q[0]), float(q[1]), prev)
    return Projection(point=np.array([p0, p1]), s=s, segment=seg, tangent=np.array([t0, t1]),
                      distance=dist)
