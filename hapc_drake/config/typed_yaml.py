"""Load YAML into typed dataclasses with pydrake's yaml_load_typed, with errors that name the
file and the field (pydrake's own messages name neither)."""

from __future__ import annotations

import dataclasses
import types
import typing
from pathlib import Path
from typing import Any, TypeVar

from pydrake.common.yaml import yaml_load, yaml_load_typed

T = TypeVar("T")


class ConfigError(ValueError):
    """A scenario or subject file that cannot be used; the message names file, field, allowed."""

    def __init__(self, file: Path | str, field: str, problem: str):
        self.file, self.field, self.problem = str(file), field, problem
        super().__init__(f"{file}: field '{field}': {problem}")


def _dataclass_of(annotation: Any) -> type | None:
    """The dataclass inside an annotation like `X`, `X | None`, `list[X]` or `dict[str, X]`."""
    if dataclasses.is_dataclass(annotation):
        return annotation
    return None


def _check_keys(raw: Any, schema: Any, path: str, file: Path) -> None:
    """Walk the raw YAML beside the schema and report unknown keys with their full path."""
    origin = typing.get_origin(schema)
    args = typing.get_args(schema)
    if origin in (typing.Union, types.UnionType):
        for arg in args:
            if arg is not type(None) and raw is not None:
                _check_keys(raw, arg, path, file)
        return
    if origin is list and isinstance(raw, list):
        for i, item in enumerate(raw):
            _check_keys(item, args[0], f"{path}[{i}]", file)
        return
    if origin is dict and isinstance(raw, dict):
        for key, item in raw.items():
            _check_keys(item, args[1], f"{path}.{key}" if path else str(key), file)
        return
    if schema in (float, int, str, bool):
        allowed = {float: (int, float), int: (int,), str: (str,), bool: (bool,)}[schema]
        if isinstance(raw, bool) and schema is not bool or not isinstance(raw, allowed):
            raise ConfigError(file, path, f"must be a {schema.__name__} (got {raw!r})")
        return
    cls = _dataclass_of(schema)
    if cls is None:
        return
    if not isinstance(raw, dict):
        raise ConfigError(file, path or "<top>", f"expected a mapping of {cls.__name__} fields")
    hints = typing.get_type_hints(cls)
    for key, item in raw.items():
        where = f"{path}.{key}" if path else str(key)
        if key not in hints:
            allowed = ", ".join(f.name for f in dataclasses.fields(cls))
            raise ConfigError(file, where, f"unknown key; allowed keys here: {allowed}")
        _check_keys(item, hints[key], where, file)


def load_typed(file: Path, schema: type[T]) -> T:
    """Read `file` into `schema` (a dataclass); unknown keys and bad types raise ConfigError."""
    file = Path(file)
    if not file.is_file():
        raise FileNotFoundError(f"{file}: no such file")
    try:
        raw = yaml_load(filename=str(file))
    except Exception as err:  # pydrake raises RuntimeError on YAML syntax errors
        raise ConfigError(file, "<top>", f"not valid YAML: {err}") from err
    _check_keys(raw if raw is not None else {}, schema, "", file)
    try:
        return yaml_load_typed(schema=schema, filename=str(file))
    except Exception as err:
        raise ConfigError(file, "<top>", f"wrong type: {err}") from err


class Checker:
    """Collects range checks for one file; `require` raises ConfigError on the first violation."""

    def __init__(self, file: Path | str, prefix: str = ""):
        self.file, self.prefix = file, prefix

    def at(self, prefix: str) -> Checker:
        """A checker for a nested section, e.g. `checker.at('controller')`."""
        joined = f"{self.prefix}.{prefix}" if self.prefix else prefix
        return Checker(self.file, joined)

    def require(self, ok: bool, field: str, allowed: str, value: Any = None) -> None:
        """Raise ConfigError naming file, field and what is allowed unless `ok`."""
        if not ok:
            where = f"{self.prefix}.{field}" if self.prefix else field
            got = "" if value is None else f" (got {value!r})"
            raise ConfigError(self.file, where, f"must be {allowed}{got}")

    def positive(self, obj: Any, *names: str) -> None:
        """Each named attribute of obj must be > 0."""
        for name in names:
            value = getattr(obj, name)
            self.require(value > 0, name, "> 0", value)

    def in_range(self, obj: Any, name: str, low: float, high: float, right_open=False) -> None:
        """Attribute within [low, high] (or [low, high) when right_open)."""
        value = getattr(obj, name)
        ok = low <= value < high if right_open else low <= value <= high
        bracket = ")" if right_open else "]"
        self.require(ok, name, f"in [{low}, {high}{bracket}", value)

    def one_of(self, obj: Any, name: str, allowed: typing.Iterable[str]) -> None:
        """Attribute must be one of the allowed strings."""
        allowed = list(allowed)
        value = getattr(obj, name)
        self.require(value in allowed, name, f"one of {allowed}", value)
