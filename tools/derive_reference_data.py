"""Derive the bundled reference path and model data from OpenSim sources.

Writes, into ``--out-dir`` (default ``models/``):

* ``reference_path.csv``     one gait cycle of the right leg's (hip, knee), 100 points per cycle,
  from the walking motion;
* ``leg_h3.sdf``, ``muscles_gait1018.yaml``, ``segments_gait1018.yaml``: the plant, the FES
  muscles' parameters and moment-arm / MTU-length sweeps, and the leg's segments, as
  ``hapc model import`` writes them for gait10dof18musc.osim (one derivation path: the
  importer, ``hapc_drake/model_import``, reads the model with OpenSim itself). Needs the
  ``opensim`` package (``pip install '.[opensim]'``); without it only the path is derived.

Sources and credit
------------------
* Musculoskeletal facts: the OpenSim model *gait10dof18musc* ("Gait10dof18musc") by Ajay Seth,
  closely based on Delp et al. (1990), Yamaguchi & Zajac (1989) and Anderson & Pandy (1999, 2001),
  from github.com/opensim-org/opensim-models, licensed Creative Commons Attribution 3.0
  (CC BY 3.0).
* Motion: ``subject01_walk_IK.mot``, inverse-kinematics result of the subject01 walking example
  distributed by the OpenSim project (CC BY 3.0).

Only numbers derived from these sources are written; the source files are not copied.

Conventions
-----------
OpenSim: hip_flexion + = flexion, knee_angle + = extension (negative = flexion). Ours: radians in
code, degrees in these data files; hip flexion +, knee flexion +. Hence knee_ours = -knee_angle,
a knee moment arm about our coordinate is -(OpenSim's), and the MTU length as a function of our
knee angle q is L_opensim(-q). OpenSim's moment arm is r = -dL/dq, which stays true in ours.

Run from the repository root:  ``python tools/derive_reference_data.py``
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

REPO_ROOT = Path(__file__).resolve().parents[1]
DEFAULT_REF_DIR = REPO_ROOT.parent / "shared" / "reference"

CREDIT_MOTION = "subject01_walk_IK.mot, subject01 walking example of the OpenSim project, CC BY 3.0"


# ----------------------------------------------------------------------------------------------
# Motion file and gait cycle
# ----------------------------------------------------------------------------------------------


def read_mot(path: Path) -> dict[str, np.ndarray]:
    """Columns of an OpenSim .mot/.sto file (tab- or space-separated after ``endheader``)."""
    lines = path.read_text().splitlines()
    try:
        start = next(i for i, line in enumerate(lines) if line.strip().lower() == "endheader")
    except StopIteration as exc:
        raise ValueError(f"{path}: no 'endheader' line") from exc
    names = lines[start + 1].split()
    rows = [[float(v) for v in line.split()] for line in lines[start + 2 :] if line.strip()]
    data = np.asarray(rows)
    if data.ndim != 2 or data.shape[1] != len(names):
        raise ValueError(f"{path}: malformed data block")
    return {name: data[:, k] for k, name in enumerate(names)}


def _refine_extremum(t: np.ndarray, y: np.ndarray, i: int) -> float:
    """Sub-sample time of the extremum at sample i (parabola through i-1, i, i+1)."""
    den = y[i - 1] - 2.0 * y[i] + y[i + 1]
    if den == 0.0:
        return float(t[i])
    shift = 0.5 * (y[i - 1] - y[i + 1]) / den
    return float(t[i] + np.clip(shift, -0.5, 0.5) * (t[i + 1] - t[i]))


def heel_strikes(t: np.ndarray, knee_flex: np.ndarray) -> list[float]:
    """Heel-strike times: the first local knee-flexion minimum after each swing peak."""
    lo, hi = float(knee_flex.min()), float(knee_flex.max())
    threshold = lo + 0.6 * (hi - lo)  # swing peaks only, not the loading-response bump
    k = knee_flex
    peaks = [
        i for i in range(1, len(k) - 1) if k[i] > threshold and k[i] >= k[i - 1] and k[i] > k[i + 1]
    ]
    strikes = []
    for p in peaks:
        for i in range(p + 1, len(k) - 1):
            if k[i] <= k[i - 1] and k[i] < k[i + 1]:
                strikes.append(_refine_extremum(t, k, i))
                break
    return strikes


def pick_cycle(motion: dict[str, np.ndarray]) -> tuple[str, float, float]:
    """(side, t0, t1) of the first complete heel-strike-to-heel-strike cycle, right leg first."""
    t = motion["time"]
    for side in ("r", "l"):
        strikes = heel_strikes(t, -motion[f"knee_angle_{side}"])
        if len(strikes) >= 2:
            return side, strikes[0], strikes[1]
    raise ValueError("no complete gait cycle in the motion for either leg")


class Fourier:
    """Real Fourier series in phase (period 1): a0 + sum a_k cos(2 pi k s) + b_k sin(2 pi k s)."""

    def __init__(self, coeffs: np.ndarray, shift: float = 0.0):
        self.coeffs = np.asarray(coeffs, dtype=float)
        self.n = (len(self.coeffs) - 1) // 2
        self.shift = shift  # evaluate f(s + shift): moves the phase origin

    @staticmethod
    def basis(s: np.ndarray, n: int) -> np.ndarray:
        s = np.atleast_1d(np.asarray(s, dtype=float))
        cols = [np.ones_like(s)]
        for k in range(1, n + 1):
            cols += [np.cos(2 * np.pi * k * s), np.sin(2 * np.pi * k * s)]
        return np.stack(cols, axis=1)

    @classmethod
    def fit(cls, s: np.ndarray, y: np.ndarray, n: int) -> Fourier:
        coeffs, *_ = np.linalg.lstsq(cls.basis(s, n), y, rcond=None)
        return cls(coeffs)

    def __call__(self, s) -> np.ndarray:
        return self.basis(np.asarray(s) + self.shift, self.n) @ self.coeffs

    def deriv(self, s) -> np.ndarray:
        s = np.atleast_1d(np.asarray(s, dtype=float)) + self.shift
        out = np.zeros_like(s)
        for k in range(1, self.n + 1):
            w = 2 * np.pi * k
            a, b = self.coeffs[2 * k - 1], self.coeffs[2 * k]
            out += -a * w * np.sin(w * s) + b * w * np.cos(w * s)
        return out

    def shifted(self, shift: float) -> Fourier:
        return Fourier(self.coeffs, self.shift + shift)


def _argext(f, lo: float, hi: float, sign: float) -> float:
    """Phase of the minimum (sign=+1) or maximum (sign=-1) of f on [lo, hi] (dense grid)."""
    s = np.linspace(lo, hi, 20001)
    return float(s[np.argmin(sign * f(s))])


def hermite(s, s0: float, s1: float, y0: float, y1: float, d0: float, d1: float) -> np.ndarray:
    """Cubic Hermite on [s0, s1] with values y and slopes d (per unit phase) at both ends."""
    h = s1 - s0
    u = (np.asarray(s) - s0) / h
    h00 = 2 * u**3 - 3 * u**2 + 1
    h10 = u**3 - 2 * u**2 + u
    h01 = -2 * u**3 + 3 * u**2
    h11 = u**3 - u**2
    return h00 * y0 + h10 * h * d0 + h01 * y1 + h11 * h * d1


class FlattenedKnee:
    """Knee curve with the loading-response bump scaled by ``keep`` above a Hermite baseline.

    The baseline is the cubic Hermite matching the knee's value and slope at heel strike (s=0)
    and at the stance knee minimum (s=s1); the bump h = knee - baseline therefore vanishes with
    its slope at both ends, and knee - (1 - keep) h is C1 there and periodic (unchanged outside).
    """

    def __init__(self, knee: Fourier, s1: float, keep: float):
        self.knee, self.s1, self.keep = knee, s1, keep
        self.ends = (float(knee(0.0)[0]), float(knee(s1)[0]))
        self.slopes = (float(knee.deriv(0.0)[0]), float(knee.deriv(s1)[0]))

    def baseline(self, s) -> np.ndarray:
        return hermite(s, 0.0, self.s1, *self.ends, *self.slopes)

    def bump(self, s) -> np.ndarray:
        s = np.mod(np.asarray(s, dtype=float), 1.0)
        inside = s <= self.s1
        return np.where(inside, self.knee(s) - self.baseline(s), 0.0)

    def __call__(self, s) -> np.ndarray:
        return self.knee(np.mod(s, 1.0)) - (1.0 - self.keep) * self.bump(s)


class MonotoneHip:
    """Hip curve whose heel-strike wiggle is removed: from the late-swing hip maximum (s_a) to
    s_b in early stance the thigh extends monotonically (cubic Hermite matching value and slope
    at both ends). Without it the path runs back over itself near heel strike, where the
    thigh's loading-response flexion and the end of swing overlap in the hip-knee plane."""

    def __init__(self, hip: Fourier, s_a: float, s_b: float):
        self.hip, self.s_a, self.s_b = hip, s_a, s_b
        self.ends = (float(hip(s_a)[0]), float(hip(s_b)[0]))
        self.slopes = (0.0, float(hip.deriv(s_b)[0]))

    def __call__(self, s) -> np.ndarray:
        s = np.mod(np.asarray(s, dtype=float), 1.0)
        u = np.where(s >= self.s_a, s, s + 1.0)  # unwrap the window [s_a, 1 + s_b]
        inside = u <= 1.0 + self.s_b
        blend = hermite(u, self.s_a, 1.0 + self.s_b, *self.ends, *self.slopes)
        return np.where(inside, blend, self.hip(s))

    @classmethod
    def fit(cls, hip: Fourier) -> MonotoneHip:
        """Smallest s_b in early stance for which the replacement is strictly decreasing."""
        s_a = _argext(hip, 0.7, 0.99, -1.0)
        for s_b in np.arange(0.15, 0.45, 0.01):
            candidate = cls(hip, s_a, float(s_b))
            grid = np.linspace(s_a, 1.0 + s_b, 2000)
            if np.all(np.diff(candidate(grid)) < 0):
                return candidate
        raise RuntimeError("no monotone hip replacement found")


def derive_path(motion: dict[str, np.ndarray], n_harmonics: int, keep: float, n_points: int):
    side, t0, t1 = pick_cycle(motion)
    t = motion["time"]
    # Our pelvis is held upright, so the hip path is the thigh's angle from the vertical:
    # hip flexion (relative to the pelvis) plus the recorded pelvis tilt.
    hip = motion[f"hip_flexion_{side}"] + motion["pelvis_tilt"]
    knee = -motion[f"knee_angle_{side}"]  # our sign: flexion +
    sel = (t >= t0) & (t <= t1)
    s = (t[sel] - t0) / (t1 - t0)
    hip_f = Fourier.fit(s, hip[sel], n_harmonics)
    knee_f = Fourier.fit(s, knee[sel], n_harmonics)
    fit_rms = (
        float(np.sqrt(np.mean((hip_f(s) - hip[sel]) ** 2))),
        float(np.sqrt(np.mean((knee_f(s) - knee[sel]) ** 2))),
    )
    # Put phase 0 exactly at the fitted curve's end-of-swing knee minimum (heel strike).
    shift = _argext(knee_f, -0.1, 0.1, +1.0)
    hip_f, knee_f = hip_f.shifted(shift), knee_f.shifted(shift)

    s_peak = _argext(knee_f, 0.0, 0.35, -1.0)  # loading-response peak
    s_swing = _argext(knee_f, 0.5, 0.95, -1.0)  # swing peak
    s_trough = _argext(knee_f, s_peak, s_swing, +1.0)  # stance knee minimum
    flat = FlattenedKnee(knee_f, s_trough, keep)
    mono_hip = MonotoneHip.fit(hip_f)

    phase = np.arange(n_points) / n_points
    info = {
        "side": side,
        "t0": t0 + shift * (t1 - t0),
        "t1": t1 + shift * (t1 - t0),
        "t0_raw": t0,
        "t1_raw": t1,
        "period": t1 - t0,
        "shift": shift,
        "fit_rms": fit_rms,
        "n_samples": int(sel.sum()),
        "s_peak": s_peak,
        "s_trough": s_trough,
        "s_swing": s_swing,
        "bump_before": float(flat.bump(s_peak)[0]),
        "bump_after": float(keep * flat.bump(s_peak)[0]),
        "knee_peak_before": float(knee_f(s_peak)[0]),
        "knee_peak_after": float(flat(s_peak)[0]),
        "knee_hs": flat.ends[0],
        "knee_trough": flat.ends[1],
        "bump_min": float(flat.bump(np.linspace(0, s_trough, 2001)).min()),
    }
    info["hip_window"] = (mono_hip.s_a, mono_hip.s_b)
    return phase, mono_hip(phase), flat(phase), flat, mono_hip, info


def c1_jumps(f, points, h: float = 1e-5) -> tuple[float, float]:
    """Max jump in value and in one-sided slope (deg per cycle) of f across the given phases."""
    dv, dd = 0.0, 0.0
    for s in points:
        left, mid, right = (float(v) for v in f(np.array([s - h, s, s + h])))
        dv = max(dv, abs(mid - left - (right - mid)) / 2)  # ~0 for a continuous f
        dd = max(dd, abs((right - mid) / h - (mid - left) / h))
    return dv, dd


def write_path_csv(path: Path, phase, hip, knee, info, n_harmonics: int, keep: float) -> None:
    side = "right" if info["side"] == "r" else "left"
    lines = [
        f"# Reference path: one gait cycle of the {side} leg's hip and knee flexion, "
        f"{len(phase)} samples uniform in time,",
        "# row i is phase i/N; the path is closed (phase 1.0 equals phase 0.0, not repeated).",
        "# Columns: phase [cycle fraction, 0..1), hip_deg, knee_deg [degrees].",
        "# Sign convention: hip flexion +, knee flexion + (knee_deg = -OpenSim knee_angle).",
        "# hip_deg is the thigh's angle from the vertical (hip_flexion + pelvis_tilt): our model",
        "# holds the pelvis upright on a body-weight-support frame.",
        f"# Phase 0 = heel strike ({side} leg), detected as "
        "the knee-flexion minimum that ends swing;",
        f"# cycle t = {info['t0']:.3f} .. {info['t1']:.3f} s (period {info['period']:.3f} s) of "
        "subject01_walk_IK.mot.",
        f"# Processing: {n_harmonics}-harmonic Fourier fit over the cycle (makes it periodic); the "
        "knee's loading-response",
        f"# flexion bump (phase 0 .. {info['s_trough']:.2f}) scaled to {keep:.3g} of its height "
        "above a cubic-Hermite baseline",
        f"# (peak {info['bump_before']:.1f} -> {info['bump_after']:.1f} deg above baseline), "
        "keeping the curve C1 and periodic.",
        f"# The thigh's heel-strike wiggle (phase {info['hip_window'][0]:.2f} .. "
        f"{info['hip_window'][1]:.2f}) is replaced by a monotone",
        "# cubic-Hermite extension, so the path does not run back over itself near heel strike.",
        f"# Source: {CREDIT_MOTION}.",
        "# Generated by tools/derive_reference_data.py; do not edit by hand.",
        "phase,hip_deg,knee_deg",
    ]
    lines += [f"{p:.2f},{h:.4f},{k:.4f}" for p, h, k in zip(phase, hip, knee, strict=True)]
    path.write_text("\n".join(lines) + "\n")


# ----------------------------------------------------------------------------------------------
# Muscles
# ----------------------------------------------------------------------------------------------
# Model data: the importer of `hapc model import`, run on gait10dof18musc
# ----------------------------------------------------------------------------------------------

# The muscles' expected roles (our signs) over the reference path's range.
EXPECTED_ROLES = (("iliopsoas", "hip", +1), ("glut_max", "hip", -1), ("rect_fem", "hip", +1),
                  ("hamstrings", "hip", -1), ("vasti", "knee", -1), ("rect_fem", "knee", -1),
                  ("bifemsh", "knee", +1), ("hamstrings", "knee", +1))


def moment_arm_over(model, name: str, joint: str, lo_deg: float, hi_deg: float):
    """(min, max) of a right muscle's moment arm (m) about a joint over [lo_deg, hi_deg]."""
    sweep = model.muscles[f"{name}_r"].sweeps[joint]
    a = np.linspace(lo_deg, hi_deg, 401)
    r = np.interp(a, sweep.angles_deg, sweep.moment_arm_m)
    return float(r.min()), float(r.max())


def derive_model(osim: Path, out_dir: Path, hip_range, knee_range) -> tuple[list[str], bool]:
    """Write the bundled model files as `hapc model import` writes them for `osim`; returns
    the names written and whether the muscles' roles hold over the path's range. Without the
    opensim package nothing is written (the names list is empty), and it says so."""
    from hapc_drake.cli.common import CommandError
    from hapc_drake.config.model_folder import BUNDLED_FILES
    from hapc_drake.model_import.importer import model_texts
    from hapc_drake.model_import.osim_reader import import_opensim, read_osim

    try:
        import_opensim()
    except CommandError as err:
        print(f"model data not derived: {err}")
        return [], True
    model = read_osim(osim)
    for kind, text in model_texts(model).items():
        if kind in BUNDLED_FILES:
            (out_dir / BUNDLED_FILES[kind]).write_text(text, encoding="utf-8")
    print(f"Model: {osim.name}, read with OpenSim {model.source.opensim_version}; total mass "
          f"{model.total_mass_kg:.4f} kg")
    print(f"Moment-arm signs (ours) over the path's range, hip {hip_range[0]:.0f}.."
          f"{hip_range[1]:.0f} deg, knee {knee_range[0]:.0f}..{knee_range[1]:.0f} deg:")
    ok_all = True
    for name, joint, sign in EXPECTED_ROLES:
        rmin, rmax = moment_arm_over(model, name, joint,
                                     *(hip_range if joint == "hip" else knee_range))
        ok = rmin > 0 if sign > 0 else rmax < 0
        ok_all &= ok
        role = "flexor" if sign > 0 else "extensor"
        print(f"  {name:<11} {joint:<5} {rmin:+.4f} .. {rmax:+.4f} m  "
              f"expected {role}: {'ok' if ok else 'WRONG'}")
    return list(BUNDLED_FILES.values()), ok_all


# ----------------------------------------------------------------------------------------------


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--osim", type=Path, default=DEFAULT_REF_DIR / "gait10dof18musc.osim")
    parser.add_argument("--motion", type=Path, default=DEFAULT_REF_DIR / "subject01_walk_IK.mot")
    parser.add_argument("--out-dir", type=Path, default=REPO_ROOT / "models")
    parser.add_argument("--harmonics", type=int, default=8, help="Fourier harmonics (default 8)")
    parser.add_argument(
        "--keep", type=float, default=1.0 / 3.0, help="fraction of the loading bump kept (1/3)"
    )
    parser.add_argument("--points", type=int, default=100, help="samples per cycle (100)")
    args = parser.parse_args(argv)

    motion = read_mot(args.motion)
    args.out_dir.mkdir(parents=True, exist_ok=True)

    # Reference path
    phase, hip, knee, flat, hip_f, info = derive_path(
        motion, args.harmonics, args.keep, args.points
    )
    write_path_csv(
        args.out_dir / "reference_path.csv", phase, hip, knee, info, args.harmonics, args.keep
    )
    leg = "right leg" if info["side"] == "r" else "left leg (the right leg had no complete cycle)"
    print(f"Gait cycle: {leg}, heel strike to heel strike")
    print(
        f"  raw detection t = {info['t0_raw']:.4f} .. {info['t1_raw']:.4f} s, "
        f"duration {info['period']:.4f} s ({info['n_samples']} samples)"
    )
    print(
        f"  phase 0 moved by {info['shift']:+.4f} cycle to the fitted knee minimum: "
        f"t = {info['t0']:.4f} .. {info['t1']:.4f} s"
    )
    print(
        f"  Fourier fit ({args.harmonics} harmonics) RMS residual: "
        f"hip {info['fit_rms'][0]:.3f} deg, knee {info['fit_rms'][1]:.3f} deg"
    )
    print(
        f"  hip range  {hip.min():7.2f} .. {hip.max():6.2f} deg "
        f"(max at phase {phase[np.argmax(hip)]:.2f}, min at {phase[np.argmin(hip)]:.2f})"
    )
    print(f"  knee range {knee.min():7.2f} .. {knee.max():6.2f} deg")
    print(
        f"  knee swing peak {float(flat(info['s_swing'])[0]):.2f} deg at phase "
        f"{info['s_swing']:.3f}; heel strike knee {info['knee_hs']:.2f} deg"
    )
    print(
        f"  flattening: window phase 0 .. {info['s_trough']:.3f} (stance knee minimum "
        f"{info['knee_trough']:.2f} deg); loading peak at phase {info['s_peak']:.3f}:"
    )
    print(
        f"    knee {info['knee_peak_before']:.2f} -> {info['knee_peak_after']:.2f} deg; "
        f"bump above baseline {info['bump_before']:.2f} -> {info['bump_after']:.2f} deg "
        f"(keep {args.keep:.3f}); min bump in window {info['bump_min']:.3f} deg"
    )
    # C1 across the seam (phase 1 -> 0) and the window ends; one-sided slopes in deg/cycle
    # differ by ~h*|f''| (a few 0.01) when the curve is C1, by O(100) at a kink.
    seams = [0.0, 1.0, info["s_trough"], *info["hip_window"]]
    jump_v, jump_d = c1_jumps(flat, seams)
    jump_vh, jump_dh = c1_jumps(hip_f, seams)
    closure = max(
        abs(float(flat(0.0)[0] - flat(1.0)[0])), abs(float(hip_f(0.0)[0] - hip_f(1.0)[0]))
    )
    print(
        f"  periodic/C1 check at phases 0, 1, {info['s_trough']:.3f}: closure {closure:.1e} deg; "
        f"knee value/slope jumps {jump_v:.1e} deg, {jump_d:.3f} deg/cycle; "
        f"hip {jump_vh:.1e}, {jump_dh:.3f}"
    )

    # Model data
    written, ok_all = derive_model(args.osim, args.out_dir, (float(hip.min()), float(hip.max())),
                                   (float(knee.min()), float(knee.max())))
    for name in ("reference_path.csv", *written):
        print(f"wrote {args.out_dir / name}")
    if not ok_all or closure > 1e-9 or jump_d > 1.0:
        print("SANITY CHECK FAILED")
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
