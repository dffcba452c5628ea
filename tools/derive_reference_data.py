"""Derive the bundled reference path, muscle data and segment facts from OpenSim sources.

Writes, into ``--out-dir`` (default ``models/``):

* ``reference_path.csv``     one gait cycle of the right leg's (hip, knee), 100 points per cycle,
* ``muscles_gait1018.yaml``  muscle parameters and moment-arm / MTU-length sweeps,
* ``segments_gait1018.yaml`` leg segment inertial facts and joint centres.

Sources and credit
------------------
* Musculoskeletal facts: the OpenSim model *gait10dof18musc* ("Gait10dof18musc") by Ajay Seth,
  closely based on Delp et al. (1990), Yamaguchi & Zajac (1989) and Anderson & Pandy (1999, 2001),
  from github.com/opensim-org/opensim-models, licensed Creative Commons Attribution 3.0
  (CC BY 3.0). The facts file is a JSON digest of that model (bodies, joints, muscle parameters
  and moment-arm/length sweeps computed with OpenSim).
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
import json
import re
import textwrap
from pathlib import Path

import numpy as np

REPO_ROOT = Path(__file__).resolve().parents[1]
DEFAULT_REF_DIR = REPO_ROOT.parent / "shared" / "reference"

MUSCLES = ("iliopsoas", "glut_max", "vasti", "bifemsh", "rect_fem", "hamstrings")
# OpenSim coordinate (right side) -> (our joint name, sign from OpenSim to ours)
COORDS = {"hip_flexion_r": ("hip", 1.0), "knee_angle_r": ("knee", -1.0)}
FOOT_BODIES = ("talus_r", "calcn_r", "toes_r")

CREDIT_MODEL = (
    "OpenSim model gait10dof18musc by Ajay Seth et al. (based on Delp et al. 1990), "
    "github.com/opensim-org/opensim-models, CC BY 3.0"
)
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


MIRRORED_VECTORS = ("location", "translation", "com_in_body")  # z is negated on the left
IGNORED_KEYS = ("meshes", "note")  # display-only


def _left(name: str) -> str:
    """Left-side name of a right-side one: 'psoas_r-P1' -> 'psoas_l-P1' ('active_range' kept)."""
    return re.sub(r"_r(?![a-z])", "_l", name)


def _mirror_ok(a, b, tol: float = 1e-12) -> bool:
    """True if b is a with z negated and _r names (bodies, coordinates, points) made _l."""
    if isinstance(a, dict):
        keys = [k for k in a if k not in IGNORED_KEYS]
        if not isinstance(b, dict) or {_left(k) for k in keys} != {
            k for k in b if k not in IGNORED_KEYS
        }:
            return False
        for key in keys:
            va, vb = a[key], b[_left(key)]
            if key in MIRRORED_VECTORS and isinstance(va, list):
                if not np.allclose([va[0], va[1], -va[2]], vb, atol=tol):
                    return False
            elif key == "z_location":  # MovingPathPoint z(q) spline
                if va["x"] != vb["x"] or not np.allclose(-np.asarray(va["y"]), vb["y"], atol=tol):
                    return False
            elif not _mirror_ok(va, vb, tol):
                return False
        return True
    if isinstance(a, list):
        return (
            isinstance(b, list)
            and len(a) == len(b)
            and all(_mirror_ok(x, y, tol) for x, y in zip(a, b, strict=True))
        )
    if isinstance(a, str):
        return b == _left(a)
    if isinstance(a, bool) or not isinstance(a, float | int):
        return a == b
    return isinstance(b, float | int) and abs(a - b) <= tol


def symmetry_report(facts: dict) -> str:
    """Check that the used muscles, leg bodies and leg joints are left/right mirror images."""
    for name in MUSCLES:
        r, left = facts["muscles"][f"{name}_r"], facts["muscles"][f"{name}_l"]
        common = [k for k in r if k in left]
        if not _mirror_ok({k: r[k] for k in common}, {k: left[k] for k in common}):
            raise ValueError(f"{name}: _l is not the mirror image of _r")
    for body in ("femur", "tibia", "talus", "calcn", "toes"):
        if not _mirror_ok(facts["bodies"][f"{body}_r"], facts["bodies"][f"{body}_l"]):
            raise ValueError(f"body {body}: _l is not the mirror image of _r")
    for joint in ("hip", "knee", "ankle", "subtalar", "mtp"):
        if not _mirror_ok(facts["joints"][f"{joint}_r"], facts["joints"][f"{joint}_l"]):
            raise ValueError(f"joint {joint}: _l is not the mirror image of _r")
    with_l = [n for n in MUSCLES if "sweeps" in facts["muscles"][f"{n}_l"]]
    for name in with_l:
        for coord, sweep in facts["muscles"][f"{name}_r"]["sweeps"].items():
            if sweep["rows"] != facts["muscles"][f"{name}_l"]["sweeps"][_left(coord)]["rows"]:
                raise ValueError(f"{name}: _l sweep differs from _r sweep for {coord}")
    sweeps = (
        "the _l sweeps equal the _r sweeps"
        if len(with_l) == len(MUSCLES)
        else "the facts file has sweeps for the _r muscles only"
        + (f" (and for {', '.join(with_l)}_l, equal)" if with_l else "")
        + ", so the _l sweeps equal the _r ones by mirror symmetry"
    )
    return (
        "the six muscles' _l parameters equal the _r ones and their path points (incl. moving "
        "and conditional points) are the _r ones with z -> -z, as are the leg bodies and joints "
        f"(hip, knee incl. its translation splines, ankle, subtalar, mtp); {sweeps}"
    )


def muscle_table(facts: dict) -> dict[str, dict]:
    """Our-convention muscle records (angles in degrees, ascending)."""
    out = {}
    for name in MUSCLES:
        rec = facts["muscles"][f"{name}_r"]
        joints = []
        for coord, (joint, sign) in COORDS.items():
            if coord not in rec["sweeps"]:
                continue
            sweep = rec["sweeps"][coord]
            cols = sweep["columns"]
            if cols != ["angle_deg", "mtu_length_m", "moment_arm_m"]:
                raise ValueError(f"{name}/{coord}: unexpected sweep columns {cols}")
            if sweep.get("other_coords") != "zero":
                raise ValueError(f"{name}/{coord}: sweep not taken with other coordinates at 0")
            rows = sorted(((sign * a, length, sign * r) for a, length, r in sweep["rows"]))
            joints.append(
                {
                    "joint": joint,
                    "angles_deg": [a for a, _, _ in rows],
                    "mtu_length_m": [length for _, length, _ in rows],
                    "moment_arm_m": [r for _, _, r in rows],
                }
            )
        out[name] = {
            "max_isometric_force_n": rec["max_isometric_force"],
            "optimal_fiber_length_m": rec["optimal_fiber_length"],
            "tendon_slack_length_m": rec["tendon_slack_length"],
            "pennation_angle_rad": rec["pennation_angle_at_optimal"],
            "max_contraction_velocity_lopt_per_s": rec["max_contraction_velocity"],
            "joints": joints,
        }
    return out


def moment_arm_consistency(table: dict) -> dict[tuple[str, str], float]:
    """Max |r - (-dL/dq)| per muscle/joint, central differences in radians (interior points)."""
    out = {}
    for name, rec in table.items():
        for j in rec["joints"]:
            q = np.radians(j["angles_deg"])
            length = np.asarray(j["mtu_length_m"])
            r = np.asarray(j["moment_arm_m"])
            d = -(length[2:] - length[:-2]) / (q[2:] - q[:-2])
            out[(name, j["joint"])] = float(np.abs(d - r[1:-1]).max())
    return out


def moment_arm_over(table: dict, name: str, joint: str, lo_deg: float, hi_deg: float):
    """(min, max) of a muscle's moment arm about a joint over [lo_deg, hi_deg] (linear interp)."""
    j = next(x for x in table[name]["joints"] if x["joint"] == joint)
    a = np.linspace(lo_deg, hi_deg, 401)
    r = np.interp(a, j["angles_deg"], j["moment_arm_m"])
    return float(r.min()), float(r.max())


# ----------------------------------------------------------------------------------------------
# Segments
# ----------------------------------------------------------------------------------------------


def _inertia_matrix(d: dict) -> np.ndarray:
    return np.array(
        [
            [d["Ixx"], d["Ixy"], d["Ixz"]],
            [d["Ixy"], d["Iyy"], d["Iyz"]],
            [d["Ixz"], d["Iyz"], d["Izz"]],
        ]
    )


def segment_facts(facts: dict) -> dict:
    bodies = facts["bodies"]
    derived = facts["derived"]
    origins = {k: np.asarray(v) for k, v in derived["body_origins_in_ground"].items()}
    coms = {k: np.asarray(v) for k, v in derived["body_coms_in_ground"].items()}
    # The lumping below adds vectors and inertias across frames, valid only if all leg frames
    # are parallel to ground in the default pose.
    for joint in ("hip_r", "knee_r", "ankle_r", "subtalar_r", "mtp_r"):
        for frame in ("parent_frame", "child_frame"):
            if any(abs(v) > 0 for v in facts["joints"][joint][frame]["orientation_xyz_body_fixed"]):
                raise ValueError(f"{joint} {frame} is rotated; lumping assumes parallel frames")
    for body in ("femur_r", "tibia_r", *FOOT_BODIES):
        want = origins[body] + np.asarray(bodies[body]["com_in_body"])
        if not np.allclose(want, coms[body], atol=1e-9):
            raise ValueError(f"{body}: derived COM in ground disagrees with com_in_body")

    def single(body: str) -> dict:
        b = bodies[body]
        inertia = b["inertia_about_com_in_body"]
        return {
            "body": body,
            "mass_kg": b["mass"],
            "com_m": list(b["com_in_body"]),
            "inertia_kgm2": {"ixx": inertia["Ixx"], "iyy": inertia["Iyy"], "izz": inertia["Izz"]},
            "products_kgm2": [inertia["Ixy"], inertia["Ixz"], inertia["Iyz"]],
        }

    masses = np.array([bodies[b]["mass"] for b in FOOT_BODIES])
    mass = float(masses.sum())
    com_ground = sum(m * coms[b] for m, b in zip(masses, FOOT_BODIES, strict=True)) / mass
    inertia = np.zeros((3, 3))
    for m, b in zip(masses, FOOT_BODIES, strict=True):
        d = coms[b] - com_ground
        inertia += _inertia_matrix(bodies[b]["inertia_about_com_in_body"])
        inertia += m * (d @ d * np.eye(3) - np.outer(d, d))
    com_tibia = com_ground - origins["tibia_r"]
    com_ankle = com_ground - origins["talus_r"]
    foot = {
        "body": "+".join(FOOT_BODIES),
        "mass_kg": mass,
        "com_m": [float(v) for v in com_tibia],
        "com_rel_ankle_m": [float(v) for v in com_ankle],
        "inertia_kgm2": {"ixx": inertia[0, 0], "iyy": inertia[1, 1], "izz": inertia[2, 2]},
        "products_kgm2": [inertia[0, 1], inertia[0, 2], inertia[1, 2]],
    }
    knee_table = sorted(
        (-row["knee_deg"], *row["tibia_origin_in_femur"][:2])
        for row in derived["knee_translation_vs_angle"]
    )
    return {
        "femur": single("femur_r"),
        "tibia": single("tibia_r"),
        "foot": foot,
        "hip_in_pelvis_m": list(facts["joints"]["hip_r"]["parent_frame"]["translation"]),
        "hip_in_pelvis_derived_m": [float(v) for v in origins["femur_r"] - origins["pelvis"]],
        "knee_in_femur_m": [float(v) for v in origins["tibia_r"] - origins["femur_r"]],
        "ankle_in_tibia_m": [float(v) for v in origins["talus_r"] - origins["tibia_r"]],
        "knee_table": knee_table,
        "total_mass_kg": facts["total_mass"],
    }


def segment_table_lines(seg: dict) -> list[str]:
    head = (
        f"{'segment':<8} {'mass kg':>8} {'com x':>9} {'com y':>9} {'com z':>9} "
        f"{'Ixx':>9} {'Iyy':>9} {'Izz':>9}  frame of com"
    )
    frames = {
        "femur": "femur (origin = hip centre)",
        "tibia": "tibia (origin = knee centre)",
        "foot": "tibia origin, ankle at 0",
    }
    lines = [head]
    for key in ("femur", "tibia", "foot"):
        s = seg[key]
        c, i = s["com_m"], s["inertia_kgm2"]
        lines.append(
            f"{key:<8} {s['mass_kg']:>8.4f} {c[0]:>9.5f} {c[1]:>9.5f} {c[2]:>9.5f} "
            f"{i['ixx']:>9.6f} {i['iyy']:>9.6f} {i['izz']:>9.6f}  {frames[key]}"
        )
    fmt = "[{:.5f}, {:.5f}, {:.5f}]".format
    lines += [
        f"hip centre in pelvis frame (m):            {fmt(*seg['hip_in_pelvis_m'])}",
        f"knee centre (tibia origin) in femur, q=0:  {fmt(*seg['knee_in_femur_m'])}",
        f"ankle centre in tibia frame (m):           {fmt(*seg['ankle_in_tibia_m'])}",
        f"foot COM relative to ankle centre (m):     {fmt(*seg['foot']['com_rel_ankle_m'])}",
    ]
    return lines


# ----------------------------------------------------------------------------------------------
# Plain YAML writing (no PyYAML needed)
# ----------------------------------------------------------------------------------------------


def num(x: float, sig: int = 10) -> str:
    """A YAML float that YAML 1.1 and 1.2 loaders both read as a float (always has a '.')."""
    x = float(x)
    if x == 0.0:
        return "0.0"
    x = float(f"{x:.{sig}g}")
    text = repr(x)
    if "e" in text or "E" in text:
        text = f"{x:.{sig + 6}f}".rstrip("0")
    if "." not in text:
        text += ".0"
    if text.endswith("."):
        text += "0"
    return text


def flow(values) -> str:
    return "[" + ", ".join(num(v) for v in values) + "]"


def comment_block(lines: list[str]) -> list[str]:
    return [("# " + line).rstrip() for line in lines]


def yaml_header(title: str) -> list[str]:
    return [
        title,
        "Units: SI (N, m, kg, s); angles in degrees (angles_deg) or radians (_rad).",
        *textwrap.wrap(f"Source: {CREDIT_MODEL}.", 92),
        "Facts taken from a JSON digest of the model (gait1018_facts.json); numbers only, the",
        "model files are not copied. Generated by tools/derive_reference_data.py; do not edit.",
        "Frames (OpenSim): x anterior, y superior, z right (lateral for the right leg).",
        "Sign convention (ours): hip flexion +, knee flexion + (= -OpenSim knee_angle).",
    ]


def write_muscles_yaml(path: Path, table: dict, seg: dict, sym_note: str) -> None:
    lines = comment_block(
        [
            *yaml_header(
                "Right-leg muscles of gait10dof18musc (the model is left/right symmetric)."
            ),
            "Moment arms are about OUR coordinates: knee moment arm = -(OpenSim's), and",
            "mtu_length_m(q) = L_opensim(-q) for the knee; r = -dL/dq holds in both conventions.",
            "Positive moment arm = flexor (hip or knee), negative = extensor. Sweeps are sorted",
            "ascending by angle. Each joint's sweep was computed with all other coordinates at 0:",
            "for the biarticular rect_fem and hamstrings the hip sweep has knee = 0 and the knee",
            "sweep has hip = 0.",
            "Muscle model in the source: Millard2012EquilibriumMuscle; max contraction velocity is",
            "in optimal fibre lengths per second.",
            *textwrap.wrap("Symmetry checked: " + sym_note + ".", 92),
            "",
            "Leg segment facts (also in segments_gait1018.yaml; inertia about the COM, kg m^2):",
            *segment_table_lines(seg),
        ]
    )
    lines.append("muscles:")
    for name, rec in table.items():
        lines.append(f"  {name}:")
        for key in (
            "max_isometric_force_n",
            "optimal_fiber_length_m",
            "tendon_slack_length_m",
            "pennation_angle_rad",
            "max_contraction_velocity_lopt_per_s",
        ):
            lines.append(f"    {key}: {num(rec[key])}")
        lines.append("    joints:")
        for j in rec["joints"]:
            lines.append(f"      - joint: {j['joint']}")
            lines.append(f"        angles_deg: {flow(j['angles_deg'])}")
            lines.append(f"        mtu_length_m: {flow(j['mtu_length_m'])}")
            lines.append(f"        moment_arm_m: {flow(j['moment_arm_m'])}")
    path.write_text("\n".join(lines) + "\n")


def write_segments_yaml(path: Path, seg: dict) -> None:
    lines = comment_block(
        [
            *yaml_header("Right-leg segment inertial facts and joint centres of gait10dof18musc."),
            "com_m is in the segment frame; inertia_kgm2 is about the COM, axes of the segment",
            "frame (parallel to ground in the default pose). femur frame origin = hip centre;",
            "tibia frame origin = knee centre (tibia origin at knee angle 0). The foot lumps",
            "talus + calcn + toes welded at ankle angle 0: its com_m is relative to the TIBIA",
            "origin (com_rel_ankle_m relative to the ankle centre), inertia by the parallel-axis",
            "theorem.",
            *textwrap.wrap(
                "Products of inertia about the COM (xy, xz, yz; not listed below): "
                + "; ".join(
                    f"{k} {', '.join(f'{v:.3g}' for v in seg[k]['products_kgm2'])}"
                    for k in ("femur", "tibia", "foot")
                )
                + ".",
                92,
            ),
            "knee_in_femur_m is the knee centre at knee angle 0; the model's knee translates",
            "slightly with angle (knee_tibia_origin_in_femur, our knee flexion +).",
            "",
            *segment_table_lines(seg),
        ]
    )
    lines.append(f"model_total_mass_kg: {num(seg['total_mass_kg'])}")
    lines.append("segments:")
    for key in ("femur", "tibia", "foot"):
        s = seg[key]
        i = s["inertia_kgm2"]
        lines.append(f"  {key}:")
        lines.append(f"    source_bodies: [{s['body'].replace('+', ', ')}]")
        lines.append(f"    mass_kg: {num(s['mass_kg'])}")
        lines.append(f"    com_m: {flow(s['com_m'])}")
        if "com_rel_ankle_m" in s:
            lines.append("    com_frame: tibia")
            lines.append(f"    com_rel_ankle_m: {flow(s['com_rel_ankle_m'])}")
        lines.append(
            f"    inertia_kgm2: {{ixx: {num(i['ixx'])}, iyy: {num(i['iyy'])}, "
            f"izz: {num(i['izz'])}}}"
        )
    knee = seg["knee_table"]
    lines += [
        "joints:",
        f"  hip_in_pelvis_m: {flow(seg['hip_in_pelvis_m'])}",
        f"  knee_in_femur_m: {flow(seg['knee_in_femur_m'])}",
        f"  ankle_in_tibia_m: {flow(seg['ankle_in_tibia_m'])}",
        "  knee_tibia_origin_in_femur:",
        f"    knee_flexion_deg: {flow([k[0] for k in knee])}",
        f"    x_m: {flow([k[1] for k in knee])}",
        f"    y_m: {flow([k[2] for k in knee])}",
    ]
    path.write_text("\n".join(lines) + "\n")


# ----------------------------------------------------------------------------------------------


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--facts", type=Path, default=DEFAULT_REF_DIR / "gait1018_facts.json")
    parser.add_argument("--motion", type=Path, default=DEFAULT_REF_DIR / "subject01_walk_IK.mot")
    parser.add_argument("--out-dir", type=Path, default=REPO_ROOT / "models")
    parser.add_argument("--harmonics", type=int, default=8, help="Fourier harmonics (default 8)")
    parser.add_argument(
        "--keep", type=float, default=1.0 / 3.0, help="fraction of the loading bump kept (1/3)"
    )
    parser.add_argument("--points", type=int, default=100, help="samples per cycle (100)")
    args = parser.parse_args(argv)

    facts = json.loads(args.facts.read_text())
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

    # Muscles
    sym_note = symmetry_report(facts)
    table = muscle_table(facts)
    seg = segment_facts(facts)
    write_muscles_yaml(args.out_dir / "muscles_gait1018.yaml", table, seg, sym_note)
    write_segments_yaml(args.out_dir / "segments_gait1018.yaml", seg)
    print("Symmetry (left vs right):")
    for line in textwrap.wrap(sym_note, 96):
        print(f"  {line}")
    print("Moment-arm consistency max |r + dL/dq| (m), interior sweep points:")
    for (name, joint), err in moment_arm_consistency(table).items():
        print(f"  {name:<11} {joint:<5} {err:.5f}")
    hip_lo, hip_hi = float(hip.min()), float(hip.max())
    knee_lo, knee_hi = float(knee.min()), float(knee.max())
    print(
        f"Moment-arm signs (ours) over the path's range, hip {hip_lo:.0f}..{hip_hi:.0f} deg, "
        f"knee {knee_lo:.0f}..{knee_hi:.0f} deg:"
    )
    expected = [
        ("iliopsoas", "hip", +1),
        ("glut_max", "hip", -1),
        ("rect_fem", "hip", +1),
        ("hamstrings", "hip", -1),
        ("vasti", "knee", -1),
        ("rect_fem", "knee", -1),
        ("bifemsh", "knee", +1),
        ("hamstrings", "knee", +1),
    ]
    ok_all = True
    for name, joint, sign in expected:
        lo, hi = (hip_lo, hip_hi) if joint == "hip" else (knee_lo, knee_hi)
        rmin, rmax = moment_arm_over(table, name, joint, lo, hi)
        ok = rmin > 0 if sign > 0 else rmax < 0
        ok_all &= ok
        role = "flexor" if sign > 0 else "extensor"
        print(
            f"  {name:<11} {joint:<5} {rmin:+.4f} .. {rmax:+.4f} m  "
            f"expected {role}: {'ok' if ok else 'WRONG'}"
        )
    print("Segments:")
    for line in segment_table_lines(seg):
        print(f"  {line}")
    for name in ("reference_path.csv", "muscles_gait1018.yaml", "segments_gait1018.yaml"):
        print(f"wrote {args.out_dir / name}")
    if not ok_all or closure > 1e-9 or jump_d > 1.0:
        print("SANITY CHECK FAILED")
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
