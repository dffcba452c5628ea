"""Shared fixtures: the bundled scenario, a helper to run one periodic tick of a system, and one
to write the bundled scenario with another plant and treadmill."""

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # as `hapc` does (hapc_drake/cli/__init__.py)

import pytest  # noqa: E402

from hapc_drake.config.data_files import scenarios_dir  # noqa: E402
from hapc_drake.config.scenario import load_scenario  # noqa: E402

TIMING_MODULES = "test_rig_"  # the rig's modules: its loop and the device emulators keep time


def pytest_collection_modifyitems(config, items):
    """Mark the tests that hold real time `timing`: the README's command runs them on their own,
    after the others have run two at a time (a test beside them would make their ticks late)."""
    for item in items:
        if item.module.__name__.startswith(TIMING_MODULES):
            item.add_marker(pytest.mark.timing)


@pytest.fixture(scope="session")
def loaded():
    """The bundled high/low-error scenario with the pilot subject."""
    return load_scenario("high_low_error")


def tick(system, context) -> None:
    """Apply the system's (single) periodic discrete update to `context`, as one 100 Hz tick."""
    context.SetDiscreteState(system.EvalUniquePeriodicDiscreteUpdate(context))


def assert_ilc_laws_hold(rows: list[dict], channels: list[str], phi: float = 0.95,
                         K0: float = 340.0) -> int:
    """The K and γ of each cycles.csv row after a leg's first are what the ILC laws give from
    the row before for the phases that were complete, and unchanged for those that were not
    (a partial cycle teaches nothing); returns the number of rows checked."""
    groups = {c.rsplit("_", 1)[0] for c in channels}
    checked = 0
    for leg in ("right", "left"):
        mine = [r for r in rows if r["leg"] == leg]
        for now, after in zip(mine[:-1], mine[1:], strict=True):
            for phase in ("stance", "swing"):
                learned = now[f"complete_{phase}"] == "1"
                for joint in ("hip", "knee"):
                    K = float(now[f"K_{joint}_{phase}"])
                    rms = float(now[f"rms_exo_{joint}_{phase}"])
                    expected = phi * K + (1 - phi) * K0 * rms if learned else K
                    assert float(after[f"K_{joint}_{phase}"]) == pytest.approx(expected,
                                                                               rel=1e-5)
                for group in groups:
                    joint = "hip" if group.startswith("hip") else "knee"
                    gamma = float(now[f"gamma_{group}_{phase}"])
                    rms = float(now[f"rms_fes_{joint}_{phase}"])
                    expected = min(1.0, max(0.0, phi * gamma + (1 - phi) * rms)) if learned \
                        else gamma
                    assert float(after[f"gamma_{group}_{phase}"]) == pytest.approx(
                        expected, rel=1e-5, abs=1e-9)
            checked += 1
    return checked


def high_low_error_with(path, *blocks: str):
    """Write the bundled high_low_error scenario to `path` with its `plant` block replaced by
    `blocks` (YAML lines such as "plant: {time_step_s: 0.01}"); returns the path."""
    text = (scenarios_dir() / "high_low_error.yaml").read_text()
    lines = [ln for ln in text.splitlines() if not ln.startswith(
        ("plant:", "  time_step", "  integrator", "  max_step"))]
    path.write_text("\n".join([*lines, *blocks]) + "\n")
    return path


# A headless browser for the tests that look at a page (the animation, the rig's live view).
import shutil  # noqa: E402

CHROMIUM = next((p for p in map(shutil.which, ("chromium", "chromium-browser",
                                               "google-chrome")) if p), None)
needs_chromium = pytest.mark.skipif(
    CHROMIUM is None, reason="no Chromium found (Debian: apt-get install chromium); the "
    "page is not rendered")


def tolerant_rig_scenario(folder):
    """rig_emulated (written into `folder`) with an exo link budget of 0.5 s and no limit on late
    ticks: a stall of this shared machine must not end a session whose subject is something
    else."""
    from hapc_drake.config.data_files import scenarios_dir

    text = (scenarios_dir() / "rig_emulated.yaml").read_text()
    file = folder / "rig_tolerant.yaml"
    file.write_text(text.replace("late_ticks_allowed: 100 ", "late_ticks_allowed: 100000 ")
                    .replace("stale_after_s: 0.030", "stale_after_s: 0.500"))
    return file
