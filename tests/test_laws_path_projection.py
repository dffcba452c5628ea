import numpy as np
import pytest

from hapc_drake.laws.path_projection import (
    Projection,
    advance_anchor,
    closest_point,
)

SQUARE = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])


def test_square_projects_onto_segment_interior():
    p = closest_point(SQUARE, np.array([0.3, -0.2]))
    assert isinstance(p, Projection)
    np.testing.assert_allclose(p.point, [0.3, 0.0], atol=1e-15)
    assert p.segment == 0
    assert p.s == pytest.approx(0.3 / 4)
    np.testing.assert_allclose(p.tangent, [1.0, 0.0])
    assert p.distance == pytest.approx(0.2)
    # third segment (1,1)->(0,1), 0.75 along it
    p = closest_point(SQUARE, np.array([0.25, 1.1]))
    np.testing.assert_allclose(p.point, [0.25, 1.0], atol=1e-15)
    assert p.segment == 2
    assert p.s == pytest.approx((2 + 0.75) / 4)
    np.testing.assert_allclose(p.tangent, [-1.0, 0.0])


def test_closing_segment_and_s_wrap():
    p = closest_point(SQUARE, np.array([-0.1, 0.4]))
    assert p.segment == 3
    np.testing.assert_allclose(p.point, [0.0, 0.4], atol=1e-15)
    assert p.s == pytest.approx((3 + 0.6) / 4)
    np.testing.assert_allclose(p.tangent, [0.0, -1.0])
    # the end of the closing segment is the start of the path: s wraps to 0
    p = closest_point(SQUARE, np.array([-0.1, 0.0]), previous_segment=3, window=1)
    np.testing.assert_allclose(p.point, [0.0, 0.0], atol=1e-15)
    assert p.s == pytest.approx(0.0, abs=1e-15)
    rng = np.random.default_rng(0)
    for q in rng.uniform(-0.5, 1.5, size=(200, 2)):
        assert 0.0 <= closest_point(SQUARE, q).s < 1.0


def _figure_eight(n=200):
    th = 2 * np.pi * np.arange(n) / n
    return np.column_stack([np.sin(th), np.sin(th) * np.cos(th)])


def test_window_prevents_jump_at_self_crossing():
    pts = _figure_eight()
    n = len(pts)
    # the branches cross at the origin: th = 0 heads along (1, 1), th = pi along (-1, 1).
    q = np.array([0.02, 0.02])  # on the th = 0 branch
    free = closest_point(pts, q)
    assert free.s < 0.02
    # a subject currently on the th = pi branch stays on it
    tracked = closest_point(pts, q, previous_segment=n // 2 - 1, window=8)
    assert tracked.s == pytest.approx(0.5, abs=0.01)
    assert abs(tracked.segment - n // 2) <= 8
    assert tracked.distance == pytest.approx(0.04 / np.sqrt(2), rel=0.02)  # to the line y = -x
    assert tracked.distance > free.distance + 0.02


def test_window_on_hairpin():
    # a long thin loop: outbound along y = 0, return along y = 0.05
    out = np.column_stack([np.linspace(0, 1, 21), np.zeros(21)])
    back = np.column_stack([np.linspace(1, 0, 21)[1:-1], np.full(19, 0.05)])
    pts = np.vstack([out, back])
    q = np.array([0.52, 0.03])  # nearer the return leg
    assert closest_point(pts, q).segment >= 20
    p = closest_point(pts, q, previous_segment=9, window=4)
    assert p.segment == 10
    np.testing.assert_allclose(p.point, [0.52, 0.0], atol=1e-12)


def test_window_wraps_modulo_n():
    q = np.array([1.1, 0.5])
    assert closest_point(SQUARE, q).segment == 1
    # window 1 around segment 3 searches segments 3 and 0 only (wrapping modulo N)
    p = closest_point(SQUARE, q, previous_segment=3, window=1)
    assert p.segment == 0
    np.testing.assert_allclose(p.point, [1.0, 0.0], atol=1e-15)
    assert p.s == pytest.approx(0.25)


def test_anchor_only_moves_forward_and_wraps():
    assert advance_anchor(-1, 7, 100) == 7
    assert advance_anchor(10, 12, 100) == 12
    assert advance_anchor(10, 9, 100) == 10  # a step back keeps the furthest point
    assert advance_anchor(98, 1, 100) == 1  # forward across the wrap
    assert advance_anchor(1, 98, 100) == 1  # backward across the wrap is not progress
