"""Dead-zone (band) on the path error, paper eq. (2), and its rate."""

from hapc_drake.laws.jit import jit


@jit
def dead_zone(err: float, r: float) -> float:
    """Error beyond the band ±r (0 inside, err ∓ r outside): the controller stays silent while
    the error is within its band."""
    if err > r:
        return err - r
    if err < -r:
        return err + r
    return 0.0


@jit
def dead_zone_rate(err: float, r: float, err_rate: float) -> float:
    """Rate of `dead_zone(err, r)` for an error changing at err_rate: err_rate outside the
    band, 0 inside (where the dead zone is flat)."""
    return err_rate if abs(err) > r else 0.0


@jit
def dead_zone_all(err, r: float, out) -> None:
    """`dead_zone` of every joint's error into `out` (one band radius for all)."""
    for j in range(err.shape[0]):
        out[j] = dead_zone(err[j], r)
