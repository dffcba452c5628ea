"""The simulated subject's physics in a results folder, as a user gets it from `hapc
simulate`: ticks.csv's agents' torques and ground reactions, summary.json's support and
strength-limit fractions, OpenSim's external_loads.mot and motion.mot agreeing with them, and
the ground carrying the weight the harness leaves."""

import csv
import json

import numpy as np
import pytest

from hapc_drake.body.treadmill import GRAVITY_M_S2
from hapc_drake.cli.main import main
from hapc_drake.config.subject import Reflex
from hapc_drake.ports import JOINT_NAMES
from tests.helpers import high_low_error_with

SUPPORT = 0.3
PILOT_KG = 80.0


def _columns(path, skip_header: bool = False) -> dict[str, np.ndarray]:
    lines = path.read_text(encoding="utf-8").splitlines()
    if skip_header:
        lines = lines[lines.index("endheader") + 1:]
    rows = list(csv.reader(lines, delimiter="\t" if skip_header else ","))
    return {name: np.array([float(r[i]) for r in rows[1:]]) for i, name in enumerate(rows[0])
            if all(_is_number(r[i]) for r in rows[1:])}


def _is_number(cell: str) -> bool:
    try:
        float(cell)
    except ValueError:
        return False
    return True


def _run(tmp_path, name: str, blocks: str, duration: float):
    scenario = high_low_error_with(tmp_path / f"{name}.yaml", blocks)
    out = tmp_path / name
    assert main(["simulate", str(scenario), "--out", str(out), "--duration", str(duration),
                 "--quiet", "--no-animation"]) == 0
    return out


def test_a_treadmill_run_logs_its_physics(tmp_path):
    out = _run(tmp_path, "walking", "treadmill: {suspended: false, body_weight_support: "
               f"{SUPPORT}}}\nplant: {{time_step_s: 0.01, discrete_solver: lagged}}", 4.4)
    ticks = _columns(out / "ticks.csv")
    summary = json.loads((out / "summary.json").read_text())
    assert summary["support"] == "treadmill"
    assert summary["body_weight_support"] == SUPPORT
    # Over whole cycles of the patient (1.1 s each) the pelvis neither rises nor sinks on
    # average, so the feet carry the weight the harness leaves: (1 − support)·m·g.
    time = ticks["time"]
    cycles = (time > 1.1) & (time <= 4.4)
    carried = (ticks["grf_vertical_right_n"] + ticks["grf_vertical_left_n"])[cycles].mean()
    assert carried == pytest.approx((1.0 - SUPPORT) * PILOT_KG * GRAVITY_M_S2, rel=0.05)
    # a foot is pushed up, never pulled down; the centre of pressure is 0 only in the air
    for side in ("right", "left"):
        vertical = ticks[f"grf_vertical_{side}_n"]
        assert vertical.min() >= 0.0
        assert np.all((ticks[f"cop_fore_aft_{side}_m"] == 0.0) | (vertical > 0.0))
    # OpenSim's files say the same as ticks.csv
    loads = _columns(out / "external_loads.mot", skip_header=True)
    motion = _columns(out / "motion.mot", skip_header=True)
    for side, s in (("right", "r"), ("left", "l")):
        assert loads[f"{s}_ground_force_vy"] == pytest.approx(ticks[f"grf_vertical_{side}_n"],
                                                              rel=1e-5, abs=1e-6)
        assert loads[f"{s}_ground_force_vx"] == pytest.approx(ticks[f"grf_fore_aft_{side}_n"],
                                                              rel=1e-5, abs=1e-6)
        assert motion[f"ankle_angle_{s}"] == pytest.approx(ticks[f"ankle_{side}_deg"],
                                                           rel=1e-5, abs=1e-6)
    assert motion["pelvis_ty"] == pytest.approx(ticks["pelvis_height_m"], rel=1e-5)
    # the strength-limit fraction is the share of ticks at the cap (strength per kg × mass)
    cap = np.tile(np.asarray(Reflex().strength_nm_per_kg) * PILOT_KG, 2)
    for j, joint in enumerate(JOINT_NAMES):
        torque = ticks[f"human_torque_{joint}_nm"]
        expected = np.mean(np.abs(torque) >= cap[j] * (1 - 1e-5))
        assert summary["whole_run"]["human_at_strength_limit_fraction"][joint] == \
            pytest.approx(expected, abs=1e-4)


def test_a_suspended_run_logs_no_ground(tmp_path):
    out = _run(tmp_path, "suspended", "treadmill: {suspended: true}\nplant: {time_step_s: 0.0}",
               1.0)
    ticks = _columns(out / "ticks.csv")
    summary = json.loads((out / "summary.json").read_text())
    assert summary["support"] == "suspended" and summary["body_weight_support"] is None
    for column in ("grf_vertical_right_n", "grf_fore_aft_left_n", "ankle_right_deg"):
        assert np.all(ticks[column] == 0.0)
    assert np.all(ticks["pelvis_height_m"] == 1.0)
    assert not (out / "external_loads.mot").exists()
    # the patient's and the muscles' torques are there: the human acts on every joint
    for joint in JOINT_NAMES:
        assert np.abs(ticks[f"human_torque_{joint}_nm"]).max() > 1.0
        assert f"fes_torque_{joint}_nm" in ticks
