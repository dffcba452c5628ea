"""A run folder's figure labels from its scenario.yaml read leniently, so that a folder from
another version still plots: only the fields the figures need, each used where it has the
expected type, anything else ignored; what is not there comes from summary.json and
ticks.csv, or the defaults, with a note saying so."""

import json
import math
from pathlib import Path

import yaml

from hapc_drake.config.scenario import ControllerConfig
from hapc_drake.config.subject import SIDES
from hapc_drake.config.typed_yaml import clipped, parse_yaml
from hapc_drake.results.plots import RunLabels

SCENARIO = "scenario.yaml"


def yaml_text(text: str, file: Path) -> object:
    """A results folder's YAML, bounded as every input file is (parse_yaml)."""
    return parse_yaml(text, file)


def json_text(text: str, file: Path) -> object:
    """A results folder's JSON."""
    return json.loads(text)


def read_mapping(file: Path, parse) -> tuple[dict, str | None]:
    """The file's top-level mapping, and why not (None if it was read); `parse(text, file)`
    (yaml_text, json_text) reads the text."""
    if not file.is_file():
        return {}, f"{file.name} missing"
    try:
        data = parse(file.read_text(encoding="utf-8"), file)
    except (OSError, UnicodeDecodeError, ValueError, yaml.YAMLError) as err:
        return {}, f"{file.name} unreadable ({clipped(str(err), 120)})"
    if not isinstance(data, dict):
        return {}, f"{file.name} holds no mapping"
    return data, None


def _get(data: dict, dotted: str):
    """The value at a dotted path of nested mappings, None where there is none."""
    for key in dotted.split("."):
        data = data.get(key) if isinstance(data, dict) else None
    return data


def _text(value) -> str | None:
    return value if isinstance(value, str) and value else None


def _degrees(value) -> float | None:
    """A finite positive number (not a bool), else None."""
    ok = isinstance(value, int | float) and not isinstance(value, bool)
    return float(value) if ok and math.isfinite(value) and value > 0 else None


def is_channel(value) -> bool:
    """Whether `value` names a stimulation channel: `<muscle>_<r|l>`."""
    return isinstance(value, str) and value.rpartition("_")[2] in SIDES and "_" in value


def ticks_channels(header: list[str]) -> tuple[str, ...]:
    """The channels ticks.csv has columns of (`fitness_<channel>`), in its order."""
    return tuple(c for name in header if name.startswith("fitness_")
                 and is_channel(c := name.removeprefix("fitness_")))


def folder_labels(folder: Path, header: list[str]) -> tuple[RunLabels, list[str]]:
    """The labels of the run in `folder` (ticks.csv's `header` given) and a note for each
    one that is not the scenario's own."""
    scenario, unread = read_mapping(folder / SCENARIO, yaml_text)
    summary, _ = read_mapping(folder / "summary.json", json_text)
    notes = [] if unread is None else [f"{unread}: names from summary.json and ticks.csv, "
                                       "defaults for the bands"]

    def fallback(field: str, instead: str) -> None:
        if unread is None:
            notes.append(f"{SCENARIO} has no usable {field}: {instead}")

    channels = _get(scenario, "channels")
    if isinstance(channels, list) and all(is_channel(c) for c in channels):
        channels = tuple(channels)
    else:
        channels = ticks_channels(header)
        fallback("channels", f"those of ticks.csv ({', '.join(channels) or 'none'})")
    behaviours = _get(scenario, "human.behaviours")
    if isinstance(behaviours, list) and all(_text(_get(b, "name")) for b in behaviours):
        behaviours = tuple(b["name"] for b in behaviours)
    else:
        blocks = summary.get("behaviours")
        behaviours = tuple(blocks) if isinstance(blocks, dict) else ()
        fallback("human.behaviours", f"those of summary.json ({', '.join(behaviours) or 'none'})")
    defaults = ControllerConfig()
    bands = {}
    for field in ("r_db_deg", "r_fesb0_deg"):
        bands[field] = _degrees(_get(scenario, f"controller.{field}"))
        if bands[field] is None:
            bands[field] = getattr(defaults, field)
            fallback(f"controller.{field}", f"path.png draws the default {bands[field]:g}°")
    labels = RunLabels(
        name=_text(scenario.get("name")) or _text(summary.get("scenario")) or folder.name,
        variant=(_text(_get(scenario, "controller.variant")) or _text(summary.get("variant"))
                 or "variant unknown"),
        channels=channels, behaviours=behaviours, r_db_deg=bands["r_db_deg"],
        r_fesb0_deg=bands["r_fesb0_deg"],
        true_muscles_differ=bool(_get(scenario, "true_muscle_overrides")))
    return labels, notes
