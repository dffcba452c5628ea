import numpy as np
import pytest

from hapc_drake.laws.dead_zone import dead_zone

R = np.deg2rad(2.0)


def test_dead_zone_branches():
    assert dead_zone(0.01, R) == 0.0
    assert dead_zone(-R, R) == 0.0
    assert dead_zone(0.1, R) == pytest.approx(0.1 - R, abs=1e-15)
    assert dead_zone(-0.1, R) == pytest.approx(-0.1 + R, abs=1e-15)


def test_dead_zone_over_a_range_and_continuous():
    err = np.array([-0.5, -R, 0.0, R, 0.5])
    np.testing.assert_allclose([dead_zone(e, R) for e in err], [-0.5 + R, 0, 0, 0, 0.5 - R],
                               atol=1e-15)
    eps = 1e-9
    assert abs(dead_zone(R + eps, R)) < 2 * eps
    assert dead_zone(0.3, 0.1) == pytest.approx(0.2) and dead_zone(0.3, 0.2) == pytest.approx(0.1)
