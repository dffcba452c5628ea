"""The live view's numbers as text: the clock; per joint the tracking error (°), the exo torque
(N·m) and its gain K; per muscle the pulse width (µs), γ and the estimated fitness μ; the
cycles, the bands, the ticks and the devices' health. One HTML block, so that a page update
sends all of them in one message (each Bokeh message costs about as much as the document's
size, whatever it carries)."""

from __future__ import annotations

import html
import math

import numpy as np

from hapc_drake.ports import LEGS
from hapc_drake.rig.view.snapshot import Snapshot

NAN_TEXT = "–"  # a value the source lacks (a replayed folder without that column)
JOINT_HEADER = ("joint", "error (°)", "exo torque (N·m)", "K (N·m/rad)")
MUSCLE_HEADER = ("muscle", "pulse width (µs)", "γ", "μ (estimated)")
TABLE_STYLE = ("border-collapse: collapse; margin: 6px 0; font-variant-numeric: tabular-nums; "
               "font-size: 14px")
CELL_STYLE = "padding: 2px 10px; border-bottom: 1px solid #ddd"


def number(value: float, digits: int) -> str:
    """`value` with `digits` decimals, a dash for NaN."""
    value = float(value)
    return NAN_TEXT if not math.isfinite(value) else f"{value:.{digits}f}"


def tagged(css_class: str, text: str) -> str:
    """`text` (escaped) in a span of `css_class` (a test, or a user style, finds it by it)."""
    return f'<span class="{css_class}">{html.escape(text)}</span>'


def joint_rows(s: Snapshot, joints: tuple[str, ...]) -> list[list[str]]:
    """Per joint: name, ε (°), exo torque (N·m), K of the current phase (N·m/rad)."""
    err = np.rad2deg(s.err)
    return [[name, number(err[j], 2), number(s.exo_torque[j], 2), number(s.stiffness[j], 1)]
            for j, name in enumerate(joints)]


def muscle_rows(s: Snapshot, channels: tuple[str, ...]) -> list[list[str]]:
    """Per muscle: name, pulse width (µs), γ of the current phase, estimated μ."""
    return [[name, number(s.pulse_width[m], 0), number(s.gamma[m], 3), number(s.fitness[m], 3)]
            for m, name in enumerate(channels)]


def status_lines(s: Snapshot, r_db: float) -> list[str]:
    """Cycles per leg, the bands (°), ticks and late ticks, then each device's health."""
    cycles = ", ".join(f"{leg} {number(c, 0)}" for leg, c in zip(LEGS, s.cycles, strict=True))
    lines = [f"cycles completed: {cycles}",
             f"FES band r_fesb {number(np.rad2deg(s.r_fesb), 2)}°, dead band r_db "
             f"{number(np.rad2deg(r_db), 2)}°",
             f"ticks {s.status.ticks}, late ticks {s.status.late_ticks}"]
    return lines + [f"{name}: {text}" for name, text in s.status.devices.items()]


def table_html(css_class: str, header: tuple[str, ...], rows: list[list[str]]) -> str:
    """A small table: names left, numbers right."""
    def cells(tag: str, values) -> str:
        return "".join(f'<{tag} style="{CELL_STYLE}; text-align: {"left" if i == 0 else "right"}'
                       f'">{html.escape(v)}</{tag}>' for i, v in enumerate(values))

    body = "".join(f"<tr>{cells('td', r)}</tr>" for r in rows)
    return (f'<table class="{css_class}" style="{TABLE_STYLE}"><tr>{cells("th", header)}</tr>'
            f"{body}</table>")


def readout_html(s: Snapshot, joints: tuple[str, ...], channels: tuple[str, ...],
                 r_db: float) -> str:
    """The whole readout: the clock, the joints' and the muscles' tables, the status lines."""
    clock = tagged("hapc-clock", clock_text(s))
    clock = f'<div style="font-size: 24px; font-weight: bold">{clock}</div>'
    status = "<br>".join(html.escape(line) for line in status_lines(s, r_db))
    return (clock + table_html("hapc-joints", JOINT_HEADER, joint_rows(s, joints))
            + table_html("hapc-muscles", MUSCLE_HEADER, muscle_rows(s, channels))
            + f'<div class="hapc-status" style="font-size: 14px">{status}</div>')


def clock_text(s: Snapshot) -> str:
    """The session clock."""
    return f"t {s.time_s:.2f} s"
