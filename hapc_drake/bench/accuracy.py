"""Accuracy at the default plant: the headline metrics of a run against the same run with the
converged reference plant, each within 2 % (or an absolute floor for values near zero)."""

import dataclasses
from dataclasses import dataclass

from hapc_drake.comparison.tables import METRICS, REFERENCE, SHORT, joint_muscles, normalised_table
from hapc_drake.config.scenario import LoadedScenario, PlantConfig

# The converged reference: the same continuous plant and stops, error-controlled third-order
# Runge-Kutta at 1e-6 and never more than 1 ms per step (halving either moves no headline
# metric by more than 0.05 %; see the README's convergence table).
REFERENCE_PLANT = PlantConfig(time_step_s=0.0, integrator="runge_kutta3", accuracy=1e-6,
                              max_step_s=0.001)
TOLERANCE = 0.02  # relative
# Absolute floors (the metric's unit) below which a difference is not counted: values near
# zero (an exoskeleton that hardly acts, a variant with FES off) make relative errors huge.
FLOORS = {"rms_tracking_error_deg": 0.01, "rms_exo_torque_nm": 0.01,
          "rms_stimulation_us": 0.1, "mean_fatigue": 1e-5, "ratio": 0.005}


def with_plant(loaded: LoadedScenario, plant: PlantConfig) -> LoadedScenario:
    """The same scenario with another plant configuration."""
    return dataclasses.replace(loaded, scenario=dataclasses.replace(loaded.scenario,
                                                                    plant=plant))


def headline_metrics(summary: dict) -> dict[str, float]:
    """The four overall metrics of the whole run and of each behaviour reached, by name
    ('whole_run.rms_exo_torque_nm', 'high_error.mean_fatigue', ...)."""
    parts = {"whole_run": summary["whole_run"], **summary["behaviours"]}
    return {f"{part}.{metric}": m["overall"][metric]
            for part, m in parts.items() if m is not None for metric in METRICS}


def comparison_ratios(summaries: dict[str, dict], loaded: LoadedScenario) -> dict[str, float]:
    """Each variant's overall metrics normalised to HAPC's ('HPC.exo', ...), as the
    comparison reports them; HAPC's own (= 1) are left out."""
    by_joint = joint_muscles(loaded.scenario.channels, loaded.subject.muscles)
    return {f"{row['variant']}.{SHORT[m]}": row[f"{SHORT[m]}_norm"]
            for row in normalised_table(summaries, by_joint) if row["variant"] != REFERENCE
            for m in METRICS if row[f"{SHORT[m]}_norm"] is not None}


def run_metrics(loaded: LoadedScenario, plant: PlantConfig, duration_s: float | None = None
                ) -> tuple[dict[str, float], dict[str, float]]:
    """Simulate every variant the scenario runs with `plant`: their headline metrics (names
    prefixed 'VARIANT.' where it runs several, plus the comparison's ratios as 'ratio.…'), and
    the wall and simulated seconds of all of them."""
    from hapc_drake.comparison.runner import variant_scenario
    from hapc_drake.results.tables import align, summary
    from hapc_drake.sim.simulate import simulate

    variants = loaded.scenario.variants or [loaded.scenario.controller.variant]
    summaries, wall, simulated = {}, 0.0, 0.0
    for variant in variants:
        case = with_plant(variant_scenario(loaded, variant) if loaded.scenario.variants
                          else loaded, plant)
        log = simulate(case, duration_s=duration_s)
        wall, simulated = wall + log.wall_s["simulate"], simulated + log.wall_s["simulated"]
        summaries[variant] = summary(align(log, len(case.scenario.channels)), case, log.wall_s)
    values = {f"{v}.{k}" if len(variants) > 1 else k: x
              for v, s in summaries.items() for k, x in headline_metrics(s).items()}
    if len(variants) > 1:
        values.update({f"ratio.{k}": x for k, x in comparison_ratios(summaries, loaded).items()})
    return values, {"simulate_s": wall, "simulated_s": simulated}


@dataclass
class Deviation:
    """One metric at the default plant against the reference."""

    name: str
    value: float
    reference: float

    @property
    def relative(self) -> float:
        """(value − reference) / |reference|; 0 when both are 0."""
        if self.reference == 0.0:
            return 0.0 if self.value == 0.0 else float("inf")
        return (self.value - self.reference) / abs(self.reference)

    @property
    def floor(self) -> float:
        """The absolute floor of this metric's kind."""
        kind = self.name.rsplit(".", 1)[-1]
        return FLOORS.get(kind, FLOORS["ratio"])

    @property
    def ok(self) -> bool:
        """Within TOLERANCE of the reference, or within the floor."""
        difference = abs(self.value - self.reference)
        return difference <= max(TOLERANCE * abs(self.reference), self.floor)


def deviations(values: dict[str, float], reference: dict[str, float]) -> list[Deviation]:
    """Every metric of `reference` with its value at the default plant."""
    return [Deviation(name, values[name], reference[name]) for name in reference]
