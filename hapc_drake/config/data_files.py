"""Locate bundled data (models/, scenarios/, sweeps/) in a source checkout and after
`pip install .`."""

from __future__ import annotations

import os
from importlib import resources
from pathlib import Path

SOURCE_ROOT = Path(__file__).resolve().parents[2]  # the checkout, when run from source
# OpenSim's reference files (CC BY 3.0) beside the checkout, as the workplace lays them out;
# never copied into the package, only used where a benchmark or test needs them.
REFERENCE_ENV = "HAPC_REFERENCE_DIR"
REFERENCE_BESIDE = Path("..") / "shared" / "reference"  # from the checkout (the README's)


def reference_dir() -> Path:
    """The folder of OpenSim's reference files: $HAPC_REFERENCE_DIR if set, else
    ../shared/reference from the working folder if it is there, else beside the source
    checkout if run from one and it is there; else the working folder's (where to put them)."""
    if os.environ.get(REFERENCE_ENV):
        return Path(os.environ[REFERENCE_ENV]).absolute()
    here = (Path.cwd() / REFERENCE_BESIDE).resolve()
    if here.is_dir():
        return here
    checkout = (SOURCE_ROOT / REFERENCE_BESIDE).resolve()
    from_source = (SOURCE_ROOT / "pyproject.toml").is_file()  # not an installed package
    return checkout if from_source and checkout.is_dir() else here


def _package_dir(package: str, source_folder: str) -> Path:
    """An installed data package, or the folder of the same name in a source checkout."""
    try:
        return Path(str(resources.files(package)))
    except ModuleNotFoundError:
        return SOURCE_ROOT / source_folder


def models_dir() -> Path:
    """Directory holding the SDFormat model, muscle data, reference path and subjects."""
    return _package_dir("hapc_drake.models", "models")


def scenarios_dir() -> Path:
    """Directory holding the bundled scenario YAML files."""
    return _package_dir("hapc_drake.scenarios", "scenarios")


def sweeps_dir() -> Path:
    """Directory holding the bundled sweep YAML files (`hapc sweep`)."""
    return _package_dir("hapc_drake.sweeps", "sweeps")


def _resolve(name_or_path: str, folder: Path, kind: str) -> Path:
    """A bundled name (without .yaml) or a path to a YAML file; clear error if neither exists."""
    candidate = Path(name_or_path)
    if candidate.suffix in (".yaml", ".yml") or candidate.parent != Path("."):
        if candidate.is_file():
            return candidate
        raise FileNotFoundError(f"{kind} file not found: {candidate}")
    bundled = folder / f"{name_or_path}.yaml"
    if bundled.is_file():
        return bundled
    if candidate.is_file():
        return candidate
    names = sorted(p.stem for p in folder.glob("*.yaml"))
    raise FileNotFoundError(
        f"no {kind} named '{name_or_path}': give a path to a YAML file or one of {names}"
    )


def resolve_scenario(name_or_path: str) -> Path:
    """Path of a scenario given as a bundled name (e.g. 'high_low_error') or a file path."""
    return _resolve(name_or_path, scenarios_dir(), "scenario")


def resolve_sweep(name_or_path: str) -> Path:
    """Path of a sweep given as a bundled name (a file of sweeps/, without .yaml) or a path."""
    return _resolve(name_or_path, sweeps_dir(), "sweep")


def resolve_subject(name_or_path: str, relative_to: Path | None = None) -> Path:
    """Path of a subject given as a bundled name (e.g. 'pilot') or a file path.

    A relative path is tried next to the scenario file first (relative_to), then the cwd.
    """
    if relative_to is not None and not Path(name_or_path).is_absolute():
        beside = relative_to.parent / name_or_path
        if beside.is_file():
            return beside
    try:
        return _resolve(name_or_path, models_dir() / "subjects", "subject")
    except FileNotFoundError as err:
        where = f" (looked beside {relative_to} and in the working folder)" if relative_to else ""
        raise FileNotFoundError(f"{err}{where}") from err
