"""A results folder's ticks.csv read back into the per-tick table (the inverse of `tick_table`),
by column name, for a simulation's folder, a rig session's, or one from another version:
unknown columns are ignored and missing ones reported, never guessed. What a simulation does
not write per tick comes from the folder's other files: K and γ from cycles.csv, the human's
behaviour from summary.json."""

import csv
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from hapc_drake.config.subject import channel_group, channel_side
from hapc_drake.ports import JOINT_NAMES, JOINTS_OF_LEG, LEGS, PHASES, joint_phase_entry
from hapc_drake.results.tables import BODY_COLUMNS, GRF_COLUMNS
from hapc_drake.results.ticks import Ticks

TICKS, CYCLES, SUMMARY = "ticks.csv", "cycles.csv", "summary.json"
SESSION_COLUMNS = frozenset({"late_ms", "lateness_ms"})  # a rig session's ticks.csv has one
# Column suffixes of the per-(phase, joint) arrays, in their phase-major order (ports.py).
JOINT_PHASE_COLUMNS = [f"{j}_{p}" for p in PHASES for j in JOINT_NAMES]
JOINT_KINDS = ("hip", "knee")  # cycles.csv names a leg's joints by kind
TIME_TOLERANCE_S = 1e-6  # times are written with 6 significant digits on a 0.01 s grid
RAD = np.pi / 180.0


def controller_columns(channels: list[str]) -> dict[str, list[str]]:
    """The per-tick columns of what the controller used and learned (K, the ILC errors, γ and
    which phases were complete), by Ticks field; a rig session's ticks.csv has them."""
    return {"stiffness": [f"K_{e}" for e in JOINT_PHASE_COLUMNS],
            "rms_exo": [f"rms_exo_{e}" for e in JOINT_PHASE_COLUMNS],
            "rms_fes": [f"rms_fes_{e}" for e in JOINT_PHASE_COLUMNS],
            "gamma": [f"gamma_{m}_{p}" for p in PHASES for m in channels],
            "complete": [f"complete_{p}_{leg}" for p in PHASES for leg in LEGS]}


@dataclass
class TicksRead:
    """The per-tick table of a folder, NaN where its files lack a field, and what each missing
    field lacks (e.g. "ticks.csv column q_right_hip", "cycles.csv")."""

    folder: Path
    ticks: Ticks
    missing: dict[str, list[str]] = field(default_factory=dict)

    def require(self, fields: tuple[str, ...]) -> None:
        """Raise ValueError naming the folder and what it lacks of `fields`."""
        lacking = list(dict.fromkeys(m for f in fields for m in self.missing.get(f, ())))
        if lacking:
            raise ValueError(f"{self.folder}: missing {'; '.join(lacking)}")


def read_header(file: Path) -> list[str]:
    """A CSV file's header (its first row; undecodable bytes replaced)."""
    with file.open(newline="", encoding="utf-8", errors="replace") as f:
        return next(csv.reader(f), [])


def read_table(file: Path) -> tuple[list[str], dict[str, list[str]], int]:
    """A CSV file's header, its columns by name and its row count, over the complete rows only
    (a session killed mid-write may leave a partial last line)."""
    with file.open(newline="", encoding="utf-8", errors="replace") as f:
        reader = csv.reader(f)
        header = next(reader, [])
        rows = [row for row in reader if len(row) == len(header)]
    return header, {name: [row[i] for row in rows] for i, name in enumerate(header)}, len(rows)


def is_rig_session(header: list[str]) -> bool:
    """Whether a ticks.csv header is a rig session's (its lateness columns), not a run's."""
    return bool(SESSION_COLUMNS & set(header))


def _numbers(cells: list[str]) -> np.ndarray | None:
    """The cells as floats, or None if any is not a number."""
    try:
        return np.array(cells, dtype=float)
    except ValueError:
        return None


def _missing_columns(file: str, names: list[str]) -> str:
    """'ticks.csv column a' / 'ticks.csv columns a, b, c, … (9 in all)'."""
    shown = ", ".join(n for i, n in enumerate(names) if i < 3)
    shown += f", … ({len(names)} in all)" if len(names) > 3 else ""
    return f"{file} column{'s' if len(names) > 1 else ''} {shown}"


class _Columns:
    """Numeric columns of one CSV file by name, recording what is missing or not numeric."""

    def __init__(self, file: str, columns: dict[str, list[str]], rows: int):
        self.file, self.columns, self.rows = file, columns, rows

    def stack(self, names: list[str], scale: float = 1.0) -> tuple[np.ndarray, list[str]]:
        """The columns side by side (rows × len(names)), NaN and a note if any is missing, or
        holds no finite number in any row (all NaN: nothing to draw or sum, so missing)."""
        values = {n: _numbers(self.columns[n]) for n in names if n in self.columns}
        bad = [n for n in names if values.get(n) is None]
        empty = [n for n in names
                 if n not in bad and self.rows and not np.isfinite(values[n]).any()]
        if bad or empty:
            notes = [_missing_columns(self.file, bad)] if bad else []
            notes += [f"{_missing_columns(self.file, empty)} (no finite number in any row)"
                      ] if empty else []
            return np.full((self.rows, len(names)), np.nan), notes
        if not names:
            return np.zeros((self.rows, 0)), []
        return np.column_stack([values[n] * scale for n in names]), []


def hold_per_cycle(time: np.ndarray, t_end: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Per tick, the value used during the cycle it belongs to: cycle r's value (one row per
    cycle, in order, ending at t_end[r]) from the tick after cycle r − 1's end through cycle
    r's end tick (K and γ change one tick later); NaN past the last recorded cycle."""
    out = np.full((len(time), *values.shape[1:]), np.nan)
    stops = np.searchsorted(time, t_end + TIME_TOLERANCE_S, side="right")
    start = 0
    for stop, value in zip(stops, values, strict=True):
        out[start:stop] = value
        start = max(start, stop)
    return out


def _from_cycles(folder: Path, time: np.ndarray, channels: list[str]
                 ) -> dict[str, tuple[np.ndarray, list[str]]]:
    """K (ticks × 8) and γ (ticks × 2k, phase-major) per tick from cycles.csv, each with what
    the file lacks for it."""
    n, k = len(time), len(channels)
    stiffness, gamma = np.full((n, len(JOINT_PHASE_COLUMNS)), np.nan), np.full((n, 2, k), np.nan)
    file = folder / CYCLES
    if not file.is_file():
        return {"stiffness": (stiffness, [CYCLES]), "gamma": (gamma.reshape(n, -1), [CYCLES])}
    _, columns, rows = read_table(file)
    table = _Columns(CYCLES, columns, rows)
    t_end, lacking = table.stack(["t_end"])
    if "leg" not in columns:
        lacking.append(_missing_columns(CYCLES, ["leg"]))
    lack_k, lack_gamma = list(lacking), list(lacking)
    for leg_index, leg in enumerate(LEGS):
        if lacking:
            break
        mine = np.array([v == leg for v in columns["leg"]], dtype=bool)
        order = np.argsort(t_end[mine, 0])
        ends = t_end[mine, 0][order]
        for kind_index, kind in enumerate(JOINT_KINDS):
            values, bad = table.stack([f"K_{kind}_{p}" for p in PHASES])
            lack_k += bad
            if not bad:
                j = JOINTS_OF_LEG[leg_index][kind_index]
                held = hold_per_cycle(time, ends, values[mine][order])
                for p in range(len(PHASES)):
                    stiffness[:, joint_phase_entry(p, j)] = held[:, p]
        for m, channel in enumerate(channels):
            if channel_side(channel) == leg:
                values, bad = table.stack([f"gamma_{channel_group(channel)}_{p}"
                                           for p in PHASES])
                lack_gamma += bad
                if not bad:
                    gamma[:, :, m] = hold_per_cycle(time, ends, values[mine][order])
    return {"stiffness": (stiffness, list(dict.fromkeys(lack_k))),
            "gamma": (gamma.reshape(n, -1), list(dict.fromkeys(lack_gamma)))}


def behaviour_from_summary(folder: Path, n: int) -> np.ndarray:
    """The human's behaviour index per tick from summary.json (behaviours run one after another
    and it holds each one's tick count as its duration); 0 throughout where it cannot tell (a
    rig session, no summary, or counts that do not add up to the ticks)."""
    zeros = np.zeros(n, dtype=int)
    try:
        summary = json.loads((folder / SUMMARY).read_text(encoding="utf-8"))
        whole = summary["whole_run"]["duration_s"]
        blocks = summary["behaviours"]
        counts = [0 if b is None else round(b["duration_s"] / whole * n) for b in blocks.values()]
    except (OSError, ValueError, KeyError, TypeError, AttributeError, ZeroDivisionError):
        return zeros
    if sum(counts) != n:
        return zeros
    return np.repeat(np.arange(len(counts)), counts)


def _phases(cells: list[str] | None, rows: int) -> np.ndarray | None:
    """stance/swing labels as 0/1, None if absent or another label."""
    index = {p: i for i, p in enumerate(PHASES)}
    if cells is None or any(c not in index for c in cells):
        return None
    return np.array([index[c] for c in cells], dtype=float).reshape(rows)


def ticks_from_csv(folder: Path, channels: list[str]) -> TicksRead:
    """`folder`'s ticks.csv as the per-tick table in SI units (every complete row; degrees →
    rad), K and γ from its own columns (a rig session) or else cycles.csv, the behaviour from
    summary.json. Raises ValueError if ticks.csv has no complete row."""
    _, columns, rows = read_table(folder / TICKS)
    if rows == 0:
        raise ValueError(f"{folder / TICKS}: no complete tick row")
    table = _Columns(TICKS, columns, rows)
    missing: dict[str, list[str]] = {}
    values: dict[str, np.ndarray] = {}

    def take(name: str, names: list[str], scale: float = 1.0) -> None:
        values[name], lacking = table.stack(names, scale)
        if lacking:
            missing[name] = lacking

    take("time", ["time"])
    for name, prefix, scale in (("q", "q_", RAD), ("q_ref", "q_ref_", RAD), ("err", "err_", RAD),
                                ("exo_torque", "exo_torque_", 1.0)):
        take(name, [f"{prefix}{j}" for j in JOINT_NAMES], scale)
    for name, prefix in (("pulse_width", "pw_"), ("activation", "act_"),
                         ("fitness", "fitness_"), ("true_fitness", "true_fitness_")):
        take(name, [f"{prefix}{m}" for m in channels])
    take("r_fesb", ["r_fesb"], RAD)
    take("cycle", [f"cycle_{leg}" for leg in LEGS])
    per_tick = controller_columns(channels)
    for name, names in per_tick.items():
        take(name, names)
    time = values["time"][:, 0]
    from_ticks = {"stiffness", "gamma"} & missing.keys()  # a simulation writes them per cycle
    if from_ticks and "time" in missing:
        missing.update({name: missing["time"] for name in from_ticks})
    elif from_ticks:
        for name, (value, lacking) in _from_cycles(folder, time, channels).items():
            if name in from_ticks:
                values[name] = value
                missing.pop(name)
                if lacking:
                    missing[name] = lacking
    phases = [_phases(columns.get(f"phase_{leg}"), rows) for leg in LEGS]
    if any(p is None for p in phases):
        missing["phase"] = [_missing_columns(TICKS, [f"phase_{leg}" for leg in LEGS])]
        phases = [np.full(rows, np.nan)] * len(LEGS)
    ticks = Ticks(
        time=time, q=values["q"], q_ref=values["q_ref"], err=values["err"],
        exo_torque=values["exo_torque"], pulse_width=values["pulse_width"],
        activation=values["activation"], fitness=values["fitness"],
        true_fitness=values["true_fitness"],
        gamma=values["gamma"].reshape(rows, len(PHASES), len(channels)),
        stiffness=values["stiffness"], rms_exo=values["rms_exo"], rms_fes=values["rms_fes"],
        r_fesb=values["r_fesb"][:, 0], phase=np.column_stack(phases), cycle=values["cycle"],
        complete=values["complete"].reshape(rows, len(PHASES), len(LEGS)),
        behaviour=behaviour_from_summary(folder, rows),
        **optional_physics(table, columns))
    return TicksRead(folder, ticks, missing)


def optional_physics(table: "_Columns", columns: dict[str, list[str]]) -> dict:
    """The simulated subject's physics columns a ticks.csv holds (written by a simulation, in
    SI units), by Ticks field; a group with any column absent stays None (unknown)."""
    groups = {"q_intended": ([f"q_intended_{j}" for j in JOINT_NAMES], np.full(4, RAD)),
              "human_torque": ([f"human_torque_{j}_nm" for j in JOINT_NAMES], np.ones(4)),
              "fes_torque": ([f"fes_torque_{j}_nm" for j in JOINT_NAMES], np.ones(4)),
              "grf": (GRF_COLUMNS, np.ones(len(GRF_COLUMNS))),
              "body": (BODY_COLUMNS, np.array([1.0, RAD, RAD]))}
    out = {}
    for name, (names, scale) in groups.items():
        if all(n in columns for n in names):
            values, lacking = table.stack(names)
            if not lacking:
                out[name] = values * scale
    return out
