"""Identification of one muscle from its isometric recording (paper §III-C, without fmincon).

1. Staircase (`preprocess`): each step's early-plateau force against its pulse width, fitted
   by the clipped linear recruitment F·clip((u − u_thr)/(u_sat − u_thr), 0, 1) (grid search
   to 1 µs), gives u_thr and u_sat.
2. Whole protocol: bounded multi-start least squares (scipy.optimize.least_squares, 'trf') of
   the forward model (`model.simulate`) against the force over u_thr, u_sat (within one
   staircase step of 1.), T_rise, T_fall, T_e, T_fat, T_rec and μ_min; F_max and the sensor's
   force offset enter linearly and are solved in closed form at every evaluation (variable
   projection).
3. β: at one stimulation frequency the model depends on β, T_fat and μ_min only through two
   combinations (`model.fatigue_equivalent`), so β is not identifiable and T_fat, μ_min are
   determined only given β. The fit runs at β = 0 (the member of the family with the largest
   μ_min, admissible whenever any member is), then maps the result exactly to the prior β
   (the subject file's, or --beta), or to the nearest admissible β if the prior is not.
4. Uncertainty: covariance σ²(JᵀJ)⁻¹ from a central-difference Jacobian at the optimum
   (β held), σ² = SSR/(n − p) (white noise assumed; correlated noise makes these SEs too
   small). A parameter with relative SE > RSE_LIMIT is flagged: "poorly determined", or
   "near zero" when its SE is within an absolute resolution (the value is ≈ 0, known to
   that resolution but not to a relative precision); pairs with |correlation| > CORR_LIMIT
   are reported; the Jacobian's β column is checked to be a combination of the T_fat, μ_min
   and T_rec columns (the numerical face of 3.).
"""

from __future__ import annotations

import dataclasses as dc
import time

import numpy as np
from scipy.optimize import least_squares

from hapc_drake.identification.model import NAMES, ModelOutput, fatigue_equivalent, simulate
from hapc_drake.identification.preprocess import (
    FitData,
    Staircase,
    noise_std,
    prepare,
    staircase_thresholds,
)
from hapc_drake.identification.recording import Recording

# Relative standard error above which a parameter is flagged (README "How the fit works"):
# at 30 % the 95 % interval (±1.96 SE) is ±59 % of the value, nearly a factor of two, too wide
# for a patient's own value; below it the value is more than 3 SE from 0.
RSE_LIMIT = 0.30
CORR_LIMIT = 0.95    # |correlation| above which two parameters are reported as trading off
# Absolute resolution: a parameter over RSE_LIMIT whose SE is below this is "near zero", not
# "poorly determined" (T_e = 0 is the first-order law; μ_min or u_thr may be ~0; the offset's
# resolution is the sensor noise).
ABS_FLOOR = {"t_e_s": 0.005, "mu_min": 0.02, "u_thr_us": 10.0}
FLAGGED = ("poorly determined", "near zero")  # the statuses of a relative SE over RSE_LIMIT


@dc.dataclass(frozen=True)
class Estimate:
    """One parameter: value, standard error (None if held), status and a sentence why."""

    name: str
    value: float
    se: float | None
    status: str        # "ok", one of FLAGGED, "conditional", "correlated", "held"
    note: str = ""

    @property
    def rse(self) -> float | None:
        """Relative standard error (None if held or the value is 0)."""
        if self.se is None or self.value == 0:
            return None
        return self.se / abs(self.value)

    @property
    def flagged(self) -> bool:
        """Whether the relative standard error is over RSE_LIMIT (status one of FLAGGED)."""
        return self.status in FLAGGED


@dc.dataclass(frozen=True)
class BetaFamily:
    """The (β, T_fat, μ_min) that fit a single-frequency recording equally well."""

    beta: np.ndarray            # admissible β values (grid)
    t_fat_s: np.ndarray
    mu_min: np.ndarray
    jacobian_r2: float          # R² of the β column of J on the T_fat, μ_min, T_rec columns

    @property
    def beta_range(self) -> tuple[float, float]:
        return float(self.beta[0]), float(self.beta[-1])


@dc.dataclass(frozen=True)
class FitResult:
    """Everything the report, the subject file and the figure need."""

    theta: np.ndarray               # ordered as model.NAMES, β at the held value
    estimates: dict[str, Estimate]
    correlation: np.ndarray         # over NAMES (β row/column 0: held), conditional on β
    beta_source: str
    beta_family: BetaFamily
    stim_frequency_hz: float
    staircase: Staircase
    data: FitData
    model: ModelOutput
    rms_n: float
    r2: float
    noise_n: float
    n_samples: int
    starts: list[float]             # quick-phase ½·SSR of each start (N²), sorted
    wall_s: float
    warnings: tuple[str, ...]

    def value(self, name: str) -> float:
        return float(self.theta[NAMES.index(name)])


NONLINEAR = ("u_thr_us", "u_sat_us", "t_rise_s", "t_fall_s", "t_e_s", "t_fat_s", "t_rec_s",
             "mu_min")
_NL = np.array([NAMES.index(n) for n in NONLINEAR])
_IF, _IO, _IB = NAMES.index("f_max_n"), NAMES.index("offset_n"), NAMES.index("beta")


def _bounds(stair: Staircase, f_scale: float) -> tuple[np.ndarray, np.ndarray]:
    """Search box per parameter (physiological ranges; u_thr, u_sat within one step of 1.)."""
    s = stair.step_us
    thr_lo, thr_hi = max(0.0, stair.u_thr_us - s), stair.u_thr_us + s
    sat_lo, sat_hi = stair.u_sat_us - s, stair.u_sat_us + s
    if sat_lo <= thr_hi:  # close thresholds: split the overlap
        mid = 0.5 * (stair.u_thr_us + stair.u_sat_us)
        thr_hi, sat_lo = mid - 0.5, mid + 0.5
    lo = {"f_max_n": 0.0, "offset_n": -np.inf, "u_thr_us": thr_lo, "u_sat_us": sat_lo,
          "t_rise_s": 0.01, "t_fall_s": 0.01, "t_e_s": 0.0, "t_fat_s": 2.0, "t_rec_s": 2.0,
          "mu_min": 0.0, "beta": 0.0}
    hi = {"f_max_n": np.inf, "offset_n": np.inf, "u_thr_us": thr_hi, "u_sat_us": sat_hi,
          "t_rise_s": 2.0, "t_fall_s": 2.0, "t_e_s": 0.5, "t_fat_s": 2000.0,
          "t_rec_s": 2000.0, "mu_min": 0.95, "beta": 1.0}
    return np.array([lo[n] for n in NAMES]), np.array([hi[n] for n in NAMES])


def _starts(first: np.ndarray, lo: np.ndarray, hi: np.ndarray, n: int, seed: int
            ) -> list[np.ndarray]:
    """`first` and n − 1 seeded random starts: time constants log-uniform in plausible
    ranges, T_e and μ_min uniform (u_thr, u_sat stay at the staircase's values)."""
    rng = np.random.default_rng(seed)
    ranges = {"t_rise_s": (0.05, 0.6), "t_fall_s": (0.05, 0.6), "t_fat_s": (15.0, 200.0),
              "t_rec_s": (15.0, 300.0)}
    out = [first]
    for _ in range(n - 1):
        x = first.copy()
        for name, (a, b) in ranges.items():
            x[NAMES.index(name)] = np.exp(rng.uniform(np.log(a), np.log(b)))
        x[NAMES.index("t_e_s")] = rng.uniform(0.0, 0.08)
        x[NAMES.index("mu_min")] = rng.uniform(0.02, 0.5)
        out.append(np.clip(x, lo, hi))
    return out


def jacobian(fun, theta: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Central differences (one-sided at a bound) of the residual vector per parameter."""
    cols = []
    for i in range(len(theta)):
        span = hi[i] - lo[i]
        typical = max(abs(theta[i]), 1e-2 * span if np.isfinite(span) else 1.0)
        h = 1e-4 * typical
        up, down = theta.copy(), theta.copy()
        up[i] = min(theta[i] + h, hi[i])
        down[i] = max(theta[i] - h, lo[i])
        cols.append((fun(up) - fun(down)) / (up[i] - down[i]))
    return np.stack(cols, axis=1)


def covariance(J: np.ndarray, sigma2: float) -> np.ndarray:
    """σ²(JᵀJ)⁻¹ with column scaling; a flat direction gives a huge variance, not a crash."""
    norms = np.linalg.norm(J, axis=0)
    norms[norms == 0] = 1.0
    Js = J / norms
    g = Js.T @ Js
    try:
        inv = np.linalg.inv(g)
    except np.linalg.LinAlgError:
        inv = np.linalg.pinv(g, hermitian=True)
    return sigma2 * inv / np.outer(norms, norms)


def _correlation(cov: np.ndarray) -> np.ndarray:
    sd = np.sqrt(np.maximum(np.diag(cov), 1e-300))
    return np.clip(cov / np.outer(sd, sd), -1.0, 1.0)


def beta_family(theta0: np.ndarray, stim_frequency_hz: float, lo: np.ndarray,
                hi: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """β on a 0.001 grid with the equivalent (T_fat, μ_min) of `theta0`, admissible only
    (both inside the search box)."""
    it, im, ir = NAMES.index("t_fat_s"), NAMES.index("mu_min"), NAMES.index("t_rec_s")
    grid = np.round(np.arange(0.0, 1.0005, 0.001), 3)
    pairs = np.array([fatigue_equivalent(theta0[it], theta0[ir], theta0[im], theta0[_IB], b,
                                         stim_frequency_hz) for b in grid])
    ok = ((pairs[:, 0] >= lo[it]) & (pairs[:, 0] <= hi[it]) & (pairs[:, 1] >= lo[im])
          & (pairs[:, 1] <= hi[im]))
    return grid[ok], pairs[ok, 0], pairs[ok, 1]


def _with_beta(canon: np.ndarray, beta: float, stim_frequency_hz: float) -> np.ndarray:
    """The canonical (β = 0) fit expressed at `beta`: the same force, other T_fat, μ_min."""
    it, im = NAMES.index("t_fat_s"), NAMES.index("mu_min")
    theta = canon.copy()
    theta[it], theta[im] = fatigue_equivalent(canon[it], canon[NAMES.index("t_rec_s")],
                                              canon[im], canon[_IB], beta, stim_frequency_hz)
    theta[_IB] = beta
    return theta


def _inside(theta: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> bool:
    return bool(np.all(np.isfinite(theta)) and np.all(theta >= lo) and np.all(theta <= hi))


def fit_recording(rec: Recording, prior: dict[str, float], beta_source: str = "prior",
                  stim_frequency_hz: float = 25.0, n_starts: int = 4, seed: int = 0,
                  rate_hz: float | None = None) -> FitResult:
    """Fit one muscle's recording. `prior` holds starting values for t_rise_s, t_fall_s,
    t_e_s, t_fat_s, t_rec_s, mu_min and the value β is held at (`beta`), e.g. the subject
    file's entry; `beta_source` says where β came from (for the report)."""
    started = time.perf_counter()
    if not 0 < stim_frequency_hz < 100:
        raise ValueError(f"stimulation frequency must be in (0, 100) Hz (got {stim_frequency_hz})")
    if n_starts < 1:
        raise ValueError(f"need at least one start (got {n_starts})")
    data = prepare(rec, rate_hz)
    noise = noise_std(data)
    stair = staircase_thresholds(data, noise)
    y = data.force_n[data.mask]
    lo, hi = _bounds(stair, float(np.nanmax(np.abs(data.force_n))))

    def residual(theta: np.ndarray) -> np.ndarray:
        """Model − measured force (N) at every measured sample, all of theta given."""
        out = simulate(theta, data.pulse_width_us, data.dt_s, stim_frequency_hz)
        return out.force_n[data.mask] - y

    def complete(theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """theta with F_max and offset solved by linear least squares, and its residual."""
        x = theta.copy()
        x[_IF], x[_IO] = 1.0, 0.0
        g = simulate(x, data.pulse_width_us, data.dt_s, stim_frequency_hz).force_n[data.mask]
        gm, ym = g.mean(), y.mean()
        var = float(np.dot(g - gm, g - gm))
        gain = max(float(np.dot(g - gm, y - ym)) / var, 0.0) if var > 0 else 0.0
        x[_IF], x[_IO] = gain, ym - gain * gm
        return x, x[_IO] + gain * g - y

    def solve(x0: np.ndarray, max_nfev: int | None, tol: float) -> tuple[np.ndarray, float]:
        def fun(z: np.ndarray) -> np.ndarray:
            x = x0.copy()
            x[_NL] = z
            return complete(x)[1]
        scale = np.maximum(np.abs(x0[_NL]), (hi[_NL] - lo[_NL]) * 1e-2)
        sol = least_squares(fun, x0[_NL], bounds=(lo[_NL], hi[_NL]), x_scale=scale,
                            method="trf", tr_solver="lsmr", max_nfev=max_nfev, ftol=tol,
                            xtol=tol, gtol=tol)
        x = x0.copy()
        x[_NL] = sol.x
        return complete(x)[0], float(sol.cost)

    # β = 0: the canonical member of the (β, T_fat, μ_min) family (see the module docstring).
    beta_prior = float(prior["beta"])
    canon_prior = dict(prior)
    canon_prior["t_fat_s"], canon_prior["mu_min"] = fatigue_equivalent(
        prior["t_fat_s"], prior["t_rec_s"], prior["mu_min"], beta_prior, 0.0, stim_frequency_hz)
    if not np.isfinite(canon_prior["t_fat_s"]):
        canon_prior["t_fat_s"], canon_prior["mu_min"] = prior["t_fat_s"], prior["mu_min"]
    first = np.array([1.0, 0.0, stair.u_thr_us, stair.u_sat_us, *(canon_prior[n] for n in (
        "t_rise_s", "t_fall_s", "t_e_s", "t_fat_s", "t_rec_s", "mu_min")), 0.0])
    first = np.clip(first, lo, hi)
    trials = [solve(x0, 20, 1e-6) for x0 in _starts(first, lo, hi, n_starts, seed)]
    order = np.argsort([c for _, c in trials])
    refined = sorted((solve(trials[i][0], None, 1e-10) for i in order[:2]), key=lambda r: r[1])
    canon, cost = refined[0]
    n = int(data.mask.sum())
    p_free = len(NAMES) - 1
    sigma2 = 2.0 * cost / max(n - p_free, 1)
    warnings = list(stair.notes)
    if len(refined) > 1 and refined[1][1] - cost > sigma2:
        warnings.append("the best two starts ended at different optima (½·ΔSSR = "
                        f"{refined[1][1] - cost:.3g} N²): rerun with more --starts")

    # Map to the held β (the prior, or the nearest admissible value).
    betas, t_fats, mu_mins = beta_family(canon, stim_frequency_hz, lo, hi)
    theta = _with_beta(canon, beta_prior, stim_frequency_hz)
    if not _inside(theta, lo, hi) and len(betas):
        beta_held = float(betas[np.argmin(np.abs(betas - beta_prior))])
        theta = _with_beta(canon, beta_held, stim_frequency_hz)
        warnings.append(f"beta = {beta_prior:g} ({beta_source}) does not fit this recording "
                        f"(it would need mu_min < 0 or T_fat out of range); held at the nearest "
                        f"value that does, {beta_held:g}")
        beta_source = f"nearest admissible to {beta_prior:g} {beta_source}"
    if len(betas) == 0:  # cannot happen for a canonical fit inside the box; be safe
        betas, t_fats, mu_mins = (theta[[_IB]], theta[[NAMES.index("t_fat_s")]],
                                  theta[[NAMES.index("mu_min")]])

    J = jacobian(residual, theta, lo, hi)
    free = np.arange(len(NAMES)) != _IB
    cov = np.zeros((len(NAMES), len(NAMES)))
    cov[np.ix_(free, free)] = covariance(J[:, free], sigma2)
    corr = _correlation(cov)
    corr[_IB, :] = corr[:, _IB] = 0.0
    corr[_IB, _IB] = 1.0
    basis = J[:, [NAMES.index("t_fat_s"), NAMES.index("mu_min"), NAMES.index("t_rec_s")]]
    coef, *_ = np.linalg.lstsq(basis, J[:, _IB], rcond=None)
    r2_beta = float(1.0 - np.sum((J[:, _IB] - basis @ coef) ** 2) / np.sum(J[:, _IB] ** 2))
    family = BetaFamily(betas, t_fats, mu_mins, r2_beta)
    estimates = _classify(theta, cov, corr, lo, hi, family, beta_source, stim_frequency_hz,
                          noise)

    model = simulate(theta, data.pulse_width_us, data.dt_s, stim_frequency_hz)
    resid = model.force_n[data.mask] - y
    rms = float(np.sqrt(np.mean(resid**2)))
    r2 = float(1.0 - np.sum(resid**2) / np.sum((y - y.mean()) ** 2))
    if rms > 2.0 * max(noise, 1e-9):
        warnings.append(f"residual RMS {rms:.3g} N is {rms / max(noise, 1e-9):.1f}× the sensor "
                        f"noise ({noise:.3g} N): the model does not explain all of the force")
    return FitResult(theta, estimates, corr, beta_source, family, stim_frequency_hz, stair,
                     data, model, rms, r2, noise, n, sorted(c for _, c in trials),
                     time.perf_counter() - started, tuple(warnings))


def _classify(theta: np.ndarray, cov: np.ndarray, corr: np.ndarray, lo: np.ndarray,
              hi: np.ndarray, family: BetaFamily, beta_source: str, f_hz: float,
              noise: float) -> dict[str, Estimate]:
    """Status of every parameter from its SE (given β) and the correlations."""
    b0, b1 = family.beta_range
    linked = ("t_fat_s", "mu_min")
    out: dict[str, Estimate] = {}
    floors = {**ABS_FLOOR, "offset_n": max(noise, 1e-9)}
    for i, name in enumerate(NAMES):
        value = float(theta[i])
        if i == _IB:
            out[name] = Estimate(
                name, value, None, "held",
                f"not identifiable at one stimulation frequency ({f_hz:g} Hz): every beta in "
                f"[{b0:.3f}, {b1:.3f}] fits exactly as well with T_fat and mu_min adjusted "
                f"(Jacobian: beta's column is {family.jacobian_r2:.6f} explained by T_fat's, "
                f"mu_min's and T_rec's); held at {value:g} ({beta_source})")
            continue
        se = float(np.sqrt(max(cov[i, i], 0.0)))
        partners = [(NAMES[j], float(corr[i, j])) for j in range(len(NAMES))
                    if j not in (i, _IB) and abs(corr[i, j]) > CORR_LIMIT]
        floor = floors.get(name, 0.0)
        over = se > RSE_LIMIT * abs(value)
        notes = [_over_limit(value, se, floor)] if over else []
        if name in linked:
            j = linked.index(name)
            series = family.t_fat_s if j == 0 else family.mu_min
            notes.append(f"given beta only: for beta in [{b0:.3f}, {b1:.3f}] it would be "
                         f"{series[0]:.4g} ... {series[-1]:.4g}")
        if partners:
            notes.append("correlated with " + ", ".join(f"{q} (r = {r:+.3f})"
                                                         for q, r in partners))
        span = hi[i] - lo[i]
        if np.isfinite(span) and min(value - lo[i], hi[i] - value) <= 1e-3 * span:
            side = "lower" if value - lo[i] <= hi[i] - value else "upper"
            notes.append(f"at the {side} bound of the search range [{lo[i]:g}, {hi[i]:g}]"
                         + (" (0 = first-order activation)" if name == "t_e_s" else ""))
        flag = "near zero" if se <= floor else "poorly determined"
        status = (flag if over else "conditional" if name in linked
                  else "correlated" if partners else "ok")
        out[name] = Estimate(name, value, se, status, "; ".join(notes))
    return out


def _over_limit(value: float, se: float, floor: float) -> str:
    """Why a parameter is flagged: its relative SE against RSE_LIMIT, and whether its SE is
    within the absolute resolution `floor` (a value near 0, known to that resolution)."""
    rse = f"{100 * se / abs(value):.0f} %" if value else "unbounded (the value is 0)"
    why = f"relative SE {rse} is over the {100 * RSE_LIMIT:.0f} % limit"
    if se > floor:
        return why
    return (f"{why}: the value is within {1 / RSE_LIMIT:.1f} SE of 0, and its SE {se:.3g} is "
            f"within the absolute resolution {floor:.3g}: known to that resolution, not to a "
            "relative precision")


MIN_R2 = 0.8  # below this the model explains too little of the force to be used
MAX_RESIDUAL_TO_NOISE = 3.0  # a fit this far above the sensor noise missed the data's shape


def fit_problems(result: FitResult) -> list[str]:
    """Why a fit must not go into a subject file (empty if it may): a failed or degenerate
    fit (R² or a parameter not finite, F_max ≤ 0, R² below MIN_R2) or one whose residual is
    far above the sensor noise (e.g. a force spike dominating it)."""
    problems = []
    if not np.all(np.isfinite(result.theta)):
        bad = [n for n, v in zip(NAMES, result.theta, strict=True) if not np.isfinite(v)]
        problems.append(f"parameters not finite: {', '.join(bad)}")
    if not np.isfinite(result.r2) or result.r2 < MIN_R2:
        problems.append(f"R² {result.r2:.4g} (need ≥ {MIN_R2})")
    if not result.value("f_max_n") > 0:
        problems.append(f"F_max {result.value('f_max_n'):.4g} N (need > 0: no force response)")
    if not result.rms_n <= MAX_RESIDUAL_TO_NOISE * max(result.noise_n, 1e-9):
        problems.append(f"RMS residual {result.rms_n:.4g} N is more than "
                        f"{MAX_RESIDUAL_TO_NOISE:g}× the sensor noise {result.noise_n:.4g} N "
                        "(the model misses the data's shape: a spike, drift or another "
                        "protocol?)")
    return problems

