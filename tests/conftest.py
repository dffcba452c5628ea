"""Package-wide fixtures: the bundled scenario. (Helpers the tests share are in
tests/helpers.py; the rig's fixtures and its `timing` marking in tests/rig/conftest.py.)"""

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # as `hapc` does (hapc_drake/cli/__init__.py)

import pytest  # noqa: E402

from hapc_drake.config.scenario import load_scenario  # noqa: E402


@pytest.fixture(scope="session")
def loaded():
    """The bundled high/low-error scenario with the pilot subject."""
    return load_scenario("high_low_error")
