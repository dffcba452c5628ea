import numpy as np
import pytest

from hapc_drake.laws.path_projection import Projection, closest_point, progress_gap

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
    p = closest_point(SQUARE, np.array([-0.1, -0.1]))
    np.testing.assert_allclose(p.point, [0.0, 0.0], atol=1e-15)
    assert p.s == pytest.approx(0.0, abs=1e-15)
    rng = np.random.default_rng(0)
    for q in rng.uniform(-0.5, 1.5, size=(200, 2)):
        assert 0.0 <= closest_point(SQUARE, q).s < 1.0


def _figure_eight(n=200):
    th = 2 * np.pi * np.arange(n) / n
    return np.column_stack([np.sin(th), np.sin(th) * np.cos(th)])


def _distance_to_path(points: np.ndarray, q: np.ndarray) -> float:
    """Point-to-path distance by the textbook formula on every segment (vectorised)."""
    a, b = points, np.roll(points, -1, axis=0)
    ab = b - a
    t = np.clip(np.einsum("ij,ij->i", q - a, ab) / np.einsum("ij,ij->i", ab, ab), 0.0, 1.0)
    return float(np.min(np.linalg.norm(a + t[:, None] * ab - q, axis=1)))


def test_whole_path_is_searched_whatever_the_previous_point():
    pts = _figure_eight()
    rng = np.random.default_rng(3)
    for q in rng.uniform(-1.2, 1.2, size=(300, 2)):
        exact = _distance_to_path(pts, q)
        for previous in (None, 0.0, 0.3, 0.77):
            assert closest_point(pts, q, previous).distance == pytest.approx(exact, abs=1e-12)


def test_near_tie_keeps_the_branch_continuous_with_the_previous_point():
    pts = _figure_eight()
    # the branches cross at the origin: th = 0 heads along (1, 1), th = pi along (-1, 1).
    q = np.array([0.02, 0.021])  # 0.0007 from the th = 0 branch, 0.029 from th = pi
    free = closest_point(pts, q)
    assert free.s < 0.02 or free.s > 0.98
    # a leg on the th = pi branch stays on it when the other branch is within the tolerance
    kept = closest_point(pts, q, previous_s=0.49, tie=0.05)
    assert kept.s == pytest.approx(0.5, abs=0.01)
    assert kept.distance == pytest.approx(0.041 / np.sqrt(2), rel=0.02)  # to the line y = -x
    # ... and leaves it when the other branch is closer by more than the tolerance
    assert closest_point(pts, q, previous_s=0.49, tie=0.01).distance == pytest.approx(
        free.distance, abs=1e-15)


def test_hairpin_tie():
    # a long thin loop: outbound along y = 0, return along y = 0.05
    out = np.column_stack([np.linspace(0, 1, 21), np.zeros(21)])
    back = np.column_stack([np.linspace(1, 0, 21)[1:-1], np.full(19, 0.05)])
    pts = np.vstack([out, back])
    q = np.array([0.52, 0.03])  # 0.02 from the return leg, 0.03 from the outbound one
    assert closest_point(pts, q).segment >= 20
    assert closest_point(pts, q, previous_s=0.25, tie=0.005).segment >= 20
    p = closest_point(pts, q, previous_s=0.25, tie=0.015)
    assert p.segment == 10
    np.testing.assert_allclose(p.point, [0.52, 0.0], atol=1e-12)
    assert p.distance == pytest.approx(0.03)


def test_tolerance_does_not_bias_within_a_branch():
    # the previous point far along the same side: the foot point is still the exact one
    p = closest_point(SQUARE, np.array([0.3, -0.2]), previous_s=0.2, tie=0.5)
    np.testing.assert_allclose(p.point, [0.3, 0.0], atol=1e-15)


def test_progress_gap_wraps():
    assert progress_gap(0.95, 0.05) == pytest.approx(0.1)
    assert progress_gap(0.05, 0.95) == pytest.approx(0.1)
    assert progress_gap(0.2, 0.7) == pytest.approx(0.5)
    assert progress_gap(0.3, 0.3) == 0.0
