"""Load YAML into typed dataclasses with pydrake's yaml_load_typed, with errors that name the
file and the field (pydrake's own messages name neither). One validation path for every
number: the raw walk refuses NaN and ±inf and wrong shapes, and each numeric field declares
its plausible range beside its default (`ranged`), checked by `check_ranges`."""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from pathlib import Path
from typing import Any, TypeVar

import yaml
from pydrake.common.yaml import yaml_load_typed

from hapc_drake.config.limits import Bound

T = TypeVar("T")


SHORT_CHARS = 60  # at most this much of an offending value goes into a message


def cut(text: str, limit: int) -> str:
    """`text` whole, or its first `limit` characters, `…` and its length."""
    return text if len(text) <= limit else f"{text[:limit]}… ({len(text)} characters)"


def short(value: Any, limit: int = SHORT_CHARS) -> str:
    """A value as a message may quote it: its repr, cut to `limit` characters with its length
    said (a message never carries a whole file or a megabyte of YAML)."""
    if isinstance(value, (list, tuple, dict, set)) and len(value) > limit:
        return f"<{type(value).__name__} of {len(value)} items>"
    return cut(repr(value), limit)


def clipped(text: str, limit: int = 200) -> str:
    """Text as a message may carry it: on one line, cut to `limit` characters."""
    return cut(" ".join(str(text).split()), limit)


class ConfigError(ValueError):
    """A scenario or subject file that cannot be used; the message names file, field, allowed."""

    def __init__(self, file: Path | str, field: str, problem: str):
        self.file, self.field, self.problem = str(file), field, problem
        super().__init__(f"{file}: field '{field}': {problem}")


def ranged(default: Any, low: float, high: float, unit: str = "", *, low_open: bool = False,
           high_open: bool = False) -> Any:
    """A dataclass field with its default and plausible range (a list default is copied)."""
    metadata = {"range": Bound(low, high, unit, low_open, high_open)}
    if isinstance(default, list):
        return dataclasses.field(default_factory=lambda: list(default), metadata=metadata)
    return dataclasses.field(default=default, metadata=metadata)


def check_ranges(obj: Any, check: Checker) -> None:
    """Every ranged field of the dataclass `obj` (and of the dataclasses inside it, in lists
    too) inside its range; raises ConfigError naming the first that is not. Mappings of
    dataclasses (a subject's muscles) are checked entry by entry by their own validator."""
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        bound = f.metadata.get("range")
        if bound is not None:
            if isinstance(value, list):
                for i, v in enumerate(value):
                    check.require(bound.allows(v), f"{f.name}[{i}]", bound.text(), v)
            elif value is not None:
                check.require(bound.allows(value), f.name, bound.text(), value)
        elif dataclasses.is_dataclass(value):
            check_ranges(value, check.at(f.name))
        elif isinstance(value, list):
            for i, item in enumerate(value):
                if dataclasses.is_dataclass(item):
                    check_ranges(item, check.at(f"{f.name}[{i}]"))


def unranged_numbers(cls: type, prefix: str = "") -> list[str]:
    """Dotted paths of the numeric fields of `cls` (and its nested dataclasses) that declare
    no range: a test keeps this empty, so no number escapes the checks."""
    missing = []
    for f in dataclasses.fields(cls):
        hint = typing.get_type_hints(cls)[f.name]
        args = [a for a in typing.get_args(hint) if a is not type(None)]
        inner = args[-1] if args else hint
        path = f"{prefix}{f.name}"
        if dataclasses.is_dataclass(inner):
            missing += unranged_numbers(inner, f"{path}.")
        elif ((hint in (int, float) or inner in (int, float)) and "range" not in f.metadata
              and typing.get_origin(hint) is not dict):
            missing.append(path)
    return missing


def field_reference(cls: type, prefix: str = "") -> list[tuple[str, str, str]]:
    """(dotted path, default, allowed range) of every ranged field of `cls` and its nested
    dataclasses (`[i]` for a list's items, `.<name>` for a mapping's), for the README and
    `hapc scenarios --fields`."""
    rows = []
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        args = [a for a in typing.get_args(hints[f.name]) if a is not type(None)]
        inner = args[-1] if args else hints[f.name]
        origin = typing.get_origin(hints[f.name])
        path = f"{prefix}{f.name}"
        if "range" in f.metadata:
            default = f.default if f.default is not dataclasses.MISSING else f.default_factory()
            rows.append((path, "—" if default in (None, []) else f"{default}",
                         f.metadata["range"].text().removeprefix("in ")))
        elif dataclasses.is_dataclass(inner):
            nested = "[i]" if origin is list else ".<name>" if origin is dict else ""
            rows += field_reference(inner, f"{path}{nested}.")
    return rows


class _UniqueKeyLoader(yaml.SafeLoader):
    """PyYAML's safe loader, refusing a mapping that repeats a key ("last one wins" hides
    mistakes)."""


def _mapping_without_repeats(loader: _UniqueKeyLoader, node: yaml.MappingNode) -> dict:
    loader.flatten_mapping(node)
    seen: dict = {}
    for key_node, _ in node.value:
        key = loader.construct_object(key_node, deep=True)
        if key in seen:
            line = key_node.start_mark.line + 1
            raise yaml.constructor.ConstructorError(
                None, None, f"duplicate key {short(key)} (line {line}; first on line {seen[key]})",
                key_node.start_mark)
        seen[key] = key_node.start_mark.line + 1
    return loader.construct_mapping(node, deep=True)


_UniqueKeyLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG,
                                 _mapping_without_repeats)


# YAML input is bounded before it is walked: its size, its nesting and what its aliases
# expand to (an "alias bomb" of a few lines would otherwise expand to billions of nodes).
MAX_YAML_BYTES = 1_000_000
MAX_YAML_DEPTH = 40
MAX_YAML_NODES = 100_000
MAX_YAML_STRING = 10_000  # characters of one string value (a name, a description, a path)


def _expanded_extent(root: yaml.Node) -> tuple[int, int]:
    """(nodes, depth) of a composed YAML document with every alias expanded, computed over
    the node graph once (each node's extent is remembered: linear in the file)."""
    extent: dict[int, tuple[int, int]] = {}
    stack: list[tuple[yaml.Node, bool]] = [(root, False)]
    while stack:
        node, children_done = stack.pop()
        if id(node) in extent:
            continue
        if isinstance(node, yaml.ScalarNode):
            extent[id(node)] = (1, 1)
            continue
        children = ([n for pair in node.value for n in pair] if isinstance(node, yaml.MappingNode)
                    else list(node.value))
        if children_done:
            sizes = [extent[id(c)] for c in children]
            extent[id(node)] = (1 + sum(n for n, _ in sizes),
                                1 + max((d for _, d in sizes), default=0))
        else:
            stack.append((node, True))
            stack.extend((c, False) for c in children if id(c) not in extent)
    return extent[id(root)]


def parse_yaml(text: str, file: Path | str) -> Any:
    """YAML text (repeated keys refused) within MAX_YAML_DEPTH and MAX_YAML_NODES, with
    errors that say what is wrong and where."""
    loader = _UniqueKeyLoader(text)
    try:
        try:
            node = loader.get_single_node()
        except RecursionError:
            raise ConfigError(file, "<top>", f"nested too deeply (at most {MAX_YAML_DEPTH} "
                              "levels)") from None
        if node is None:
            return None
        nodes, depth = _expanded_extent(node)
        if depth > MAX_YAML_DEPTH:
            raise ConfigError(file, "<top>", f"nested {depth} levels deep (at most "
                              f"{MAX_YAML_DEPTH})")
        if nodes > MAX_YAML_NODES:
            raise ConfigError(file, "<top>", f"holds more than {MAX_YAML_NODES} values, aliases "
                              "expanded (at most that many)")
        return loader.construct_document(node)
    except yaml.MarkedYAMLError as err:  # one line: the problem and where
        mark = err.problem_mark
        at = f" (line {mark.line + 1}, column {mark.column + 1})" if mark else ""
        problem = err.problem if "line" in (err.problem or "") else f"{err.problem}{at}"
        raise ConfigError(file, "<top>", f"not valid YAML: {clipped(problem)}") from err
    except yaml.YAMLError as err:
        raise ConfigError(file, "<top>", f"not valid YAML: {clipped(str(err))}") from err
    finally:
        loader.dispose()


def _read_yaml(file: Path) -> Any:
    """The file's YAML, bounded (parse_yaml), with errors that say what is wrong."""
    if file.is_dir():
        raise ConfigError(file, "<top>", "is a folder, not a YAML file")
    if not file.is_file():
        raise FileNotFoundError(f"{file}: no such file")
    return parse_yaml(read_bounded_text(file, MAX_YAML_BYTES, "a YAML file here"), file)


def read_bounded_text(file: Path, limit: int, what: str) -> str:
    """The file's UTF-8 text, at most `limit` bytes (`what` the file is, for the message);
    ConfigError naming the file otherwise."""
    try:
        size = file.stat().st_size
        if size > limit:
            raise ConfigError(file, "<top>", f"is {size} bytes ({what} is at most {limit})")
        return file.read_bytes().decode("utf-8")
    except PermissionError:
        raise ConfigError(file, "<top>", "cannot be read: permission denied") from None
    except UnicodeDecodeError as err:
        raise ConfigError(file, "<top>", f"is not UTF-8 text ({err.reason} at byte "
                          f"{err.start})") from None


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
    if origin is list:
        if not isinstance(raw, list):
            raise ConfigError(file, path,
                              f"must be a list of {_name(args[0])} (got {short(raw)})")
        for i, item in enumerate(raw):
            _check_keys(item, args[0], f"{path}[{i}]", file)
        return
    if origin is dict:
        if not isinstance(raw, dict):
            raise ConfigError(file, path, f"must be a mapping of names to {_name(args[1])} "
                              f"(got {short(raw)})")
        for key, item in raw.items():
            _check_keys(item, args[1], f"{path}.{key}" if path else str(key), file)
        return
    if schema is float and isinstance(raw, str):
        try:  # YAML 1.1 reads 1e-4 (no dot) as a string; the typed loader reads it as a number
            raw = float(raw)
        except ValueError:
            raise ConfigError(file, path, f"must be a number (got {short(raw)})") from None
    if schema in (float, int, str, bool):
        allowed = {float: (int, float), int: (int,), str: (str,), bool: (bool,)}[schema]
        if isinstance(raw, bool) and schema is not bool or not isinstance(raw, allowed):
            raise ConfigError(file, path, f"must be a {_name(schema)} (got {short(raw)})")
        if isinstance(raw, float) and not math.isfinite(raw):
            raise ConfigError(file, path, f"must be a finite number (got {short(raw)})")
        if isinstance(raw, str) and len(raw) > MAX_YAML_STRING:
            raise ConfigError(file, path, f"must be at most {MAX_YAML_STRING} characters (got "
                              f"{len(raw)})")
        return
    cls = _dataclass_of(schema)
    if cls is None:
        return
    if not isinstance(raw, dict):
        got = (f"text of {len(raw)} characters, not YAML fields" if not path and
               isinstance(raw, str) else short(raw))  # a whole file is never quoted
        raise ConfigError(file, path or "<top>",
                          f"must be a mapping of {cls.__name__} fields (got {got})")
    hints = typing.get_type_hints(cls)
    for key, item in raw.items():
        where = f"{path}.{key}" if path else str(key)
        if key not in hints:
            allowed = ", ".join(f.name for f in dataclasses.fields(cls))
            raise ConfigError(file, where, f"unknown key; allowed keys here: {allowed}")
        _check_keys(item, hints[key], where, file)


def _name(schema: Any) -> str:
    """A type's name for a message: 'number' for float, 'whole number' for int."""
    names = {float: "number", int: "whole number", str: "string", bool: "true/false"}
    return names.get(schema, getattr(schema, "__name__", str(schema)))


def load_typed(file: Path, schema: type[T]) -> T:
    """Read `file` into `schema` (a dataclass); unknown or repeated keys, bad types and
    non-finite numbers raise ConfigError."""
    file = Path(file)
    raw = _read_yaml(file)
    _check_keys(raw if raw is not None else {}, schema, "", file)
    try:
        return yaml_load_typed(schema=schema, filename=str(file))
    except Exception as err:
        raise ConfigError(file, "<top>", f"wrong type: {clipped(str(err))}") from err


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
            got = "" if value is None else f" (got {short(value)})"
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
