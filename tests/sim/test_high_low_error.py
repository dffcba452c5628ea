"""The bundled 64-cycle scenario shows what the paper's Fig. 3 shows (issue point 7)."""

import numpy as np
import pytest

from hapc_drake.config.scenario import load_scenario
from hapc_drake.controller.reference_path import default_path
from hapc_drake.ports import JOINTS_OF_LEG
from hapc_drake.results.tables import align
from hapc_drake.sim.human import HUMAN_STATE
from hapc_drake.sim.simulate import simulate

K0 = 340.0


@pytest.fixture(scope="module")
def run():
    loaded = load_scenario("high_low_error")
    return loaded, simulate(loaded)


@pytest.fixture(scope="module")
def ticks(run):
    loaded, log = run
    return loaded, align(log, len(loaded.scenario.channels))


def _local_minima(points: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Distances from q to every segment's foot point that is a local minimum along the
    closed path (the textbook point-to-segment formula, independent of the tracker)."""
    a, ab = points, np.roll(points, -1, axis=0) - points
    t = np.clip(np.einsum("ij,ij->i", q - a, ab) / np.einsum("ij,ij->i", ab, ab), 0.0, 1.0)
    d = np.linalg.norm(a + t[:, None] * ab - q, axis=1)
    return d[(d <= np.roll(d, 1)) & (d <= np.roll(d, -1))]


def test_error_is_the_distance_to_the_path_on_every_tick(ticks):
    """|ε| per leg is the exact point-to-path distance (paper eq. 1), except at ties: ticks
    where another branch's local minimum is within the tie tolerance, and the tracker stays on
    its branch (then |ε| is that branch's distance, within the tolerance of the closest)."""
    loaded, t = ticks
    points, tie = default_path().points, np.deg2rad(
        loaded.scenario.controller.path_tie_tolerance_deg)
    ties = 0
    for leg in (0, 1):
        joints = list(JOINTS_OF_LEG[leg])
        for q, err in zip(t.q[:, joints], t.err[:, joints], strict=True):
            minima = _local_minima(points, q)
            exact = minima.min()
            distance = np.linalg.norm(err)
            if np.count_nonzero(minima <= exact + tie) > 1 and distance > exact + 1e-9:
                ties += 1
                assert distance <= exact + tie + 1e-12
                assert np.min(np.abs(minima - distance)) < 1e-9  # on the other branch
            else:
                assert distance == pytest.approx(exact, abs=1e-9)
    assert ties < 0.01 * 2 * len(t.time)


def test_every_gait_cycle_counted_once(run):
    """Each leg's cycle count follows the human's own cycles (the left leg half a cycle
    later): never more than one apart, and equal whenever that leg is mid-cycle."""
    loaded, log = run
    t = align(log, len(loaded.scenario.channels))
    human = log.signals["sim.human_state"][1:]
    phase, cycle = human[:, HUMAN_STATE.phase][:, 0], human[:, HUMAN_STATE.cycle][:, 0]
    for leg, offset in ((0, 0.0), (1, 0.5)):
        own = cycle + np.floor(phase + offset)  # wraps of this leg's phase
        leg_phase = (phase + offset) % 1.0
        assert np.all(np.abs(t.cycle[:, leg] - own) <= 1)
        mid = (leg_phase > 0.3) & (leg_phase < 0.7)
        np.testing.assert_array_equal(t.cycle[mid, leg], own[mid])


def test_all_cycles_walked(ticks):
    loaded, t = ticks
    assert t.cycle[-1].min() >= loaded.total_cycles - 2  # both legs, allowing the end effects
    assert set(np.unique(t.behaviour)) == {0, 1}


def test_high_error_half_adapts_down_while_fatigue_builds(ticks):
    loaded, t = ticks
    switch = np.flatnonzero(np.diff(t.behaviour))[0]
    assert np.all(t.stiffness[switch] < 0.6 * K0)  # every joint and phase fell below K⁰
    channels = loaded.scenario.channels
    knee = [m for m, c in enumerate(channels) if c.startswith(("quadriceps", "hamstrings"))]
    assert np.all(t.gamma[switch][:, knee] < 0.9)  # the knee muscles' γ fell below γ⁰ = 1
    stimulated = t.pulse_width[:switch].max(axis=0) > 0
    assert np.all(t.fitness[switch, stimulated] < t.fitness[0, stimulated])  # fatigue built
    assert (1 - t.fitness[switch]).max() > 0.01


def test_low_error_half_needs_less_and_muscles_recover(ticks):
    loaded, t = ticks
    switch = np.flatnonzero(np.diff(t.behaviour))[0]
    high, low = slice(0, switch), slice(switch + 1, None)

    def rms(x):
        return np.sqrt(np.mean(x * x))

    assert rms(t.err[low]) < 0.6 * rms(t.err[high])
    assert rms(t.exo_torque[low]) < 0.2 * rms(t.exo_torque[high])
    assert rms(t.pulse_width[low]) < 0.6 * rms(t.pulse_width[high])
    assert np.all(t.stiffness[-1] < t.stiffness[switch])
    tired = (1 - t.fitness[switch]) > 0.003
    assert tired.sum() >= 4
    assert np.all(t.fitness[-1, tired] > t.fitness[switch + 300, tired])  # recovering
