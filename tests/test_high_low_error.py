"""The bundled 64-cycle scenario shows what the paper's Fig. 3 shows (issue point 7)."""

import numpy as np
import pytest

from hapc_drake.config.scenario import load_scenario
from hapc_drake.results.tables import align
from hapc_drake.sim.simulate import simulate

K0 = 340.0


@pytest.fixture(scope="module")
def ticks():
    loaded = load_scenario("high_low_error")
    log = simulate(loaded)
    return loaded, align(log, len(loaded.scenario.channels))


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
