"""The paper's method put to the test: the controller hierarchy under heavy fatigue (issue 10)."""

import re

import numpy as np

from hapc_drake.config.data_files import SOURCE_ROOT
from hapc_drake.config.scenario import load_scenario
from hapc_drake.results.tables import align
from hapc_drake.sim.simulate import simulate


def fast_fatiguing(tmp_path):
    """high_low_error with a subject whose muscles tire in seconds and hardly recover, the
    controller's model and the subject alike (μ_min 0.02, T_fat 0.1 s, T_rec 300 s): the
    walker's stimulation is light (activation mostly < 0.2), so only a very short T_fat drives
    the mean fitness below 1/3 within a test's run."""
    subject = (SOURCE_ROOT / "models" / "subjects" / "pilot.yaml").read_text()
    subject = re.sub(r"t_fat_s: [0-9.]+", "t_fat_s: 0.1", subject)
    subject = re.sub(r"t_rec_s: [0-9.]+", "t_rec_s: 300.0", subject)
    subject = re.sub(r"mu_min: [0-9.]+", "mu_min: 0.02", subject)
    (tmp_path / "tired.yaml").write_text(subject)
    scenario = (SOURCE_ROOT / "scenarios" / "high_low_error.yaml").read_text()
    scenario = scenario.replace("subject: pilot", "subject: tired.yaml")
    # the four channels the walker stimulates most (the others would hold mean μ up)
    four = "channels: [hip_flexor_r, hamstrings_r, hip_flexor_l, hamstrings_l]"
    scenario = re.sub(r"channels: \[[^]]*\]", four, scenario)
    (tmp_path / "tired_walker.yaml").write_text(scenario)
    return load_scenario(str(tmp_path / "tired_walker.yaml"))


def test_the_fes_band_never_shrinks_inside_the_dead_band(tmp_path):
    loaded = fast_fatiguing(tmp_path)
    c = loaded.scenario.controller
    r_db, r0 = np.deg2rad(c.r_db_deg), np.deg2rad(c.r_fesb0_deg)
    t = align(simulate(loaded, duration_s=40.0), len(loaded.scenario.channels))
    mean_mu = t.fitness.mean(axis=1)
    assert mean_mu.min() < 1 / 3  # r⁰·mean μ < r_db: eq. 19 alone would put r_fesb < r_db
    # each tick's band from the fitness the band adapter read (the previous tick's estimate)
    expected = np.maximum(r0 * mean_mu[:-1], r_db)
    np.testing.assert_allclose(t.r_fesb[1:], expected, rtol=1e-12)
    assert t.r_fesb.min() == r_db
    held = r0 * mean_mu[:-1] < r_db
    assert held.sum() > 200  # the floor held for seconds, not a tick
