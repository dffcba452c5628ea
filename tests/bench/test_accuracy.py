"""Issue 13: the default plant agrees with the converged reference within 2 % (or the stated
absolute floors) on every headline metric of the three bundled scenarios — the whole run, each
behaviour, and the comparison's ratios — here on shortened runs."""

import dataclasses

import pytest

from hapc_drake.bench.accuracy import (
    FLOORS,
    REFERENCE_PLANT,
    TOLERANCE,
    Deviation,
    deviations,
    run_metrics,
)
from hapc_drake.config.scenario import PlantConfig, load_scenario


def shortened(name: str, cycles: int):
    """A bundled scenario with each behaviour of the human cut to `cycles` cycles."""
    loaded = load_scenario(name)
    human = loaded.scenario.human
    behaviours = [dataclasses.replace(b, cycles=cycles) for b in human.behaviours]
    scenario = dataclasses.replace(loaded.scenario, human=dataclasses.replace(
        human, behaviours=behaviours))
    return dataclasses.replace(loaded, scenario=scenario)


def metrics_of(loaded, plant: PlantConfig, duration: float | None = None) -> dict[str, float]:
    """Headline metrics of every variant the scenario runs (and the ratios, for several)."""
    return run_metrics(loaded, plant, duration)[0]


@pytest.mark.parametrize(("name", "cycles", "duration"), [
    ("high_low_error", 5, None),  # both behaviours, 10 cycles
    ("controller_comparison", 4, None),  # the four variants and their ratios
    ("pilot_experiment", 600, 15.0),  # HAPC and HPC, FES at the knees
])
def test_default_plant_agrees_with_the_converged_reference(name, cycles, duration):
    loaded = shortened(name, cycles)
    assert loaded.scenario.plant == PlantConfig()  # the bundled scenario runs the default
    reference = metrics_of(loaded, REFERENCE_PLANT, duration)
    default = metrics_of(loaded, PlantConfig(), duration)
    assert set(default) == set(reference)
    kinds = {k.rsplit(".", 1)[-1] for k in reference}
    assert {"rms_tracking_error_deg", "rms_exo_torque_nm", "rms_stimulation_us",
            "mean_fatigue"} <= kinds
    failing = [f"{d.name}: {d.value:.6g} vs {d.reference:.6g} ({100 * d.relative:+.2f} %)"
               for d in deviations(default, reference) if not d.ok]
    assert failing == []


def test_the_old_discrete_default_is_caught():
    """The check can fail: the former default (one SAP step per tick) misses the reference."""
    loaded = shortened("high_low_error", 5)
    reference = metrics_of(loaded, REFERENCE_PLANT)
    old = metrics_of(loaded, PlantConfig(time_step_s=0.01))
    assert not all(d.ok for d in deviations(old, reference))


def test_deviation_tolerance_and_floors():
    assert Deviation("whole_run.rms_exo_torque_nm", 5.10, 5.0).ok  # +2.0 %
    assert not Deviation("whole_run.rms_exo_torque_nm", 5.11, 5.0).ok  # +2.2 %
    # near zero the absolute floor decides: 0.01 N·m of torque, 1e-5 of fatigue
    assert Deviation("low_error.rms_exo_torque_nm", 0.019, 0.010).ok
    assert not Deviation("low_error.rms_exo_torque_nm", 0.021, 0.010).ok
    assert Deviation("FPC.whole_run.mean_fatigue", 8e-6, 0.0).ok
    assert Deviation("ratio.EPC.stim", 0.004, 0.0).ok  # a ratio: floor 0.005
    assert Deviation("x.rms_tracking_error_deg", 1.0, 1.0).relative == 0.0
    assert TOLERANCE == 0.02 and FLOORS["rms_stimulation_us"] == 0.1
