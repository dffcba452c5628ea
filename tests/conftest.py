"""Shared fixtures: the bundled scenario, and a helper to run one periodic tick of a system."""

import pytest

from hapc_drake.config.scenario import load_scenario


@pytest.fixture(scope="session")
def loaded():
    """The bundled high/low-error scenario with the pilot subject."""
    return load_scenario("high_low_error")


def tick(system, context) -> None:
    """Apply the system's (single) periodic discrete update to `context`, as one 100 Hz tick."""
    context.SetDiscreteState(system.EvalUniquePeriodicDiscreteUpdate(context))
