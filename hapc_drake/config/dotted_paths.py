"""Scenario fields by dotted path (`controller.phi_e`, `human.behaviours[0].cycles`,
`true_muscle_overrides.<channel>.<param>`): read, set and validate numeric fields of a checked
scenario, as sweep files and the Python API's overrides do, with errors that say what is there."""

import dataclasses as dc
import functools
import math
import numbers
import re
import types
import typing
from collections.abc import Callable, Mapping
from typing import Any

from hapc_drake.config.scenario import LoadedScenario, Scenario, validate_loaded
from hapc_drake.config.subject import MuscleParams
from hapc_drake.config.typed_yaml import ConfigError, short

OVERRIDES = "true_muscle_overrides"
_SEGMENT = re.compile(r"([A-Za-z_]\w*)((?:\[(?:0|[1-9]\d*)\])*)")

Leaf = Callable[[type, Any, str], Any]  # (int or float, the current value, its path) -> new


def set_path(scenario: Scenario, path: str, value: float) -> Scenario:
    """A copy of `scenario` with the numeric field at the dotted `path` (attributes, [index]es,
    true_muscle_overrides.<channel>.<param>) set to `value`; ValueError says what is there."""
    return _edit(scenario, path, lambda kind, _, where: as_number(kind, value, where))


def inspect_path(scenario: Scenario, path: str) -> tuple[type, Any]:
    """The kind (int or float) and current value of the numeric field at `path`."""
    found: list[tuple[type, Any]] = []

    def keep(kind: type, current: Any, _: str) -> Any:
        found.append((kind, current))
        return current

    _edit(scenario, path, keep)
    return found[0]


def _edit(scenario: Scenario, path: str, leaf: Leaf) -> Scenario:
    """The scenario rebuilt along `path` (nothing else copied, nothing mutated)."""
    steps = _steps(path)
    if steps[0] == OVERRIDES:
        return _edit_override(scenario, steps, path, leaf)
    return _at(scenario, Scenario, steps, "", leaf)


def _steps(path: str) -> list[str | int]:
    """`human.behaviours[0].cycles` -> ['human', 'behaviours', 0, 'cycles']."""
    steps: list[str | int] = []
    for segment in path.split("."):
        match = _SEGMENT.fullmatch(segment)
        if match is None:
            raise ValueError(f"{path}: not a dotted path of field names and [index]es, e.g. "
                             "controller.phi_e or human.behaviours[0].stiffness_scale")
        steps.append(match[1])
        steps += [int(i) for i in re.findall(r"\d+", match[2])]
    return steps


def _at(node: Any, hint: Any, steps: list[str | int], where: str, leaf: Leaf) -> Any:
    """A copy of `node` (of type `hint`) with its numeric part at `steps` replaced by `leaf`."""
    if not steps:
        kind = _numeric(hint)
        if kind is None:
            raise ValueError(f"{where}: {_what(node, where)}, not a number; only int or float "
                             "fields are set by path")
        return leaf(kind, node, where)
    step, rest = steps[0], steps[1:]
    if isinstance(node, list) and isinstance(step, int):
        if step >= len(node):
            raise ValueError(f"{where}[{step}]: index out of range (the scenario has "
                             f"{len(node)} {_noun(where)})")
        items = list(node)
        items[step] = _at(node[step], typing.get_args(hint)[0], rest, f"{where}[{step}]", leaf)
        return items
    if dc.is_dataclass(node) and isinstance(step, str):
        here = f"{where}.{step}" if where else step
        hints = _hints(type(node))
        if step not in hints:
            raise ValueError(f"{here}: unknown; fields here: {', '.join(hints)}")
        return dc.replace(node, **{step: _at(getattr(node, step), hints[step], rest, here, leaf)})
    shown = f"[{step}]" if isinstance(step, int) else f".{step}"
    raise ValueError(f"{where}: {_what(node, where)}, so it has no {shown}")


def _edit_override(scenario: Scenario, steps: list[str | int], path: str,
                   leaf: Leaf) -> Scenario:
    """true_muscle_overrides.<channel>.<param>: the entry is created if the scenario has none."""
    params = [name for name, hint in _hints(MuscleParams).items() if hint is float]
    if len(steps) != 3 or not all(isinstance(s, str) for s in steps):
        raise ValueError(f"{path}: an override is swept as {OVERRIDES}.<channel>.<param>")
    channel, param = steps[1], steps[2]
    if channel not in scenario.channels:
        raise ValueError(f"{OVERRIDES}.{channel}: not a channel of the scenario; its channels: "
                         f"{', '.join(scenario.channels)}")
    if param not in params:
        raise ValueError(f"{path}: unknown; a muscle's numeric parameters: {', '.join(params)}")
    overrides = {c: dict(p) for c, p in scenario.true_muscle_overrides.items()}
    entry = overrides.setdefault(channel, {})
    entry[param] = leaf(float, entry.get(param), path)
    return dc.replace(scenario, true_muscle_overrides=overrides)


@functools.cache
def _hints(cls: type) -> dict[str, Any]:
    """The field types of a dataclass (cached: every case walks the same classes)."""
    return typing.get_type_hints(cls)


def _numeric(hint: Any) -> type | None:
    """int or float for a field typed `int`, `float` or `float | None`; else None."""
    union = typing.get_origin(hint) in (typing.Union, types.UnionType)
    args = [a for a in typing.get_args(hint) if a is not type(None)] if union else [hint]
    return args[0] if len(args) == 1 and args[0] in (int, float) else None


def _noun(where: str) -> str:
    """The last field name of a path: what a list holds, for a message."""
    return where.rsplit(".", 1)[-1]


def _what(node: Any, where: str) -> str:
    """What is at a path, for a message."""
    if dc.is_dataclass(node):
        return f"a section ({type(node).__name__}: {', '.join(_hints(type(node)))})"
    if isinstance(node, list):
        last = f" to [{len(node) - 1}]" if len(node) > 1 else ""
        index = f" (index it: {where}[0]{last})" if node else ""
        return f"a list of {len(node)} {_noun(where)}{index}"
    if isinstance(node, dict):
        return f"a mapping (only {OVERRIDES}.<channel>.<param> is swept by key)"
    if isinstance(node, str):
        return f"a string ({short(node)})"
    if isinstance(node, bool):
        return f"true/false ({node})"
    if node is None:
        return "unset (None)"
    return f"a number ({node})"


def as_number(kind: type, value: Any, where: str) -> float:
    """`value` as the field's kind: finite, and whole for an int field."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(value):
        raise ValueError(f"{where}: must be a finite number (got {short(value)})")
    if kind is int:
        if not float(value).is_integer():
            raise ValueError(f"{where}: a whole-number field (got {short(value)})")
        return int(value)
    return float(value)


def overridden(loaded: LoadedScenario, values: Mapping[str, Any]) -> LoadedScenario:
    """`loaded` with the numeric field at each dotted path set to its value, checked as a
    sweep's case is; ConfigError names the scenario file and `<path> (override)`, or the field
    a check across fields refused, with the overrides that led there."""
    file, scenario = loaded.scenario_file, loaded.scenario
    for path, value in values.items():
        if not isinstance(path, str):
            raise ConfigError(file, "overrides", f"keys are dotted paths such as "
                              f"controller.phi_e (got {short(path)})")
        try:
            scenario = set_path(scenario, path, value)
        except ValueError as err:
            problem = str(err).removeprefix(f"{path}: ")
            raise ConfigError(file, f"{path} (override)", problem) from None
    result = dc.replace(loaded, scenario=scenario)
    try:
        validate_loaded(result)
        result.check_simulated_duration()
    except ConfigError as err:
        if err.field in values:
            raise ConfigError(file, f"{err.field} (override)", err.problem) from None
        said = ", ".join(f"{path} = {short(value)}" for path, value in values.items())
        raise ConfigError(file, err.field, f"{err.problem} (with the overrides {said})") from None
    return result
