"""Derive the recorded person's walking torques on the treadmill: the bundled
``models/walking_torques.csv``, the simulated patient's feed-forward
(hapc_drake.sim.human_behaviour).

The generic subject (gait10dof18musc's 75.16 kg, 1.80 m, wearing the H3 links) walks the
reference path (``models/reference_path.csv``, from ``subject01_walk_IK.mot``) at the human's
default cadence on the treadmill at full load, its ankles on the recorded ankle angle of the
same cycle. Stiff position servos hold hips, knees and ankles on that motion while the pelvis
rides free on its rail and the feet load the belt through the contact model; the servos'
torques are then the inverse dynamics of the recorded motion with the contact model's ground
reactions. The torques of the last cycles, averaged by phase, are written per unit body mass
and height (N·m / (kg·m)): hapc_drake scales them by the subject's mass × height (gravity and,
at a fixed Froude number, inertia scale so).

Sources and credit: ``subject01_walk_IK.mot``, subject01 walking example of the OpenSim
project (CC BY 3.0); the model family gait10dof18musc (Ajay Seth et al., CC BY 3.0). Only
numbers derived from them are written.

Run from the repository root:  ``python tools/derive_walking_torques.py``  (about a minute)
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from derive_reference_data import DEFAULT_REF_DIR, Fourier, pick_cycle, read_mot  # noqa: E402

from hapc_drake.body.plant import REFERENCE_HEIGHT_M, REFERENCE_MASS_KG  # noqa: E402
from hapc_drake.sim.walking import WALKING_FILE, derive_walking  # noqa: E402

REPO_ROOT = Path(__file__).resolve().parents[1]


def ankle_schedule(motion: dict[str, np.ndarray], harmonics: int = 8) -> Fourier:
    """The recorded ankle angle (rad, dorsiflexion +) of the reference path's cycle, periodic."""
    side, t0, t1 = pick_cycle(motion)
    t = motion["time"]
    inside = (t >= t0) & (t <= t1)
    phase = (t[inside] - t0) / (t1 - t0)
    return Fourier.fit(phase, np.deg2rad(motion[f"ankle_angle_{side}"][inside]), harmonics)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--motion", type=Path, default=DEFAULT_REF_DIR / "subject01_walk_IK.mot")
    parser.add_argument("--out-dir", type=Path, default=REPO_ROOT / "models")
    args = parser.parse_args(argv)
    if not args.motion.is_file():
        parser.error(f"{args.motion}: no such motion file")
    if not args.out_dir.is_dir():
        parser.error(f"--out-dir {args.out_dir}: no such folder")
    ankle = ankle_schedule(read_mot(args.motion))
    table, text = derive_walking(ankle, source=args.motion.name)
    out = args.out_dir / WALKING_FILE
    out.write_text(text, encoding="utf-8")
    per = REFERENCE_MASS_KG * REFERENCE_HEIGHT_M
    print(f"wrote {out}: peak knee extensor moment {-table.knee.min() * per:.1f} N·m, "
          f"peak vertical GRF {table.grf_vertical.max():.2f} body weights")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
