"""The live view's page: one Bokeh document per browser page, built from the scenario (the
reference path, the dead band, the channels) and redrawn every `UPDATE_MS` from the feed's
latest frame. Bokeh draws; this module only fills ColumnDataSources and widget properties
(degrees here, at the page's edge; the feed is SI).

Each property change is one websocket message whose cost grows with the document's size, so
the page is lean: one source for both legs' markers, one for both trails, one HTML readout
for every number, and the state and fault lines changed only when they change (1.5–2 ms of
the server's thread per update, measured)."""

from __future__ import annotations

import html
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from bokeh.core.property.validation import without_property_validation
from bokeh.document import Document
from bokeh.layouts import column, row
from bokeh.models import (
    Button,
    ColumnDataSource,
    Div,
    Legend,
    LegendItem,
    Line,
    Patch,
    Scatter,
    Segment,
)
from bokeh.plotting import figure

from hapc_drake.ports import JOINTS_OF_LEG, LEGS
from hapc_drake.rig.view.readout import readout_html, tagged
from hapc_drake.rig.view.snapshot import Frame

UPDATE_MS = 80  # the document's periodic callback: 12.5/s, so ≥ 10/s reach the page (at 100 ms
#                 Tornado's late callbacks, skipped, left 9.4/s with a browser beside the session)
TEXT_CHANGES_JS = """([cls, ms]) => new Promise(done => {
    const find = root => {
        const hit = root.querySelector("." + cls);
        if (hit) return hit;
        for (const el of root.querySelectorAll("*")) {
            const inner = el.shadowRoot && find(el.shadowRoot);
            if (inner) return inner;
        }
        return null;
    };
    const text = () => { const el = find(document); return el ? el.textContent : ""; };
    let last = text(), n = 0;
    const poll = setInterval(() => { const t = text(); if (t !== last) { n++; last = t; } }, 5);
    setTimeout(() => { clearInterval(poll); done(n); }, ms);
})"""
"""For a browser showing the page (playwright: `page.evaluate(TEXT_CHANGES_JS, [css_class, ms])`):
how often the text of the span of that class changed within `ms`, polled every 5 ms (Bokeh may
replace the span: found afresh each time, inside its shadow roots). The update rate as it
reaches the page, for the tests and benchmarks/live_view_cost.py."""
RANGE_MARGIN_DEG = 12.0  # the leg plots' axes: the path's extent ± the FES band and this
LEGEND_ROOM_DEG = 24.0  # and this much more on the left, where the legend stands clear
BAND_COLOURS = {"fes": "#fde0b6", "dead": "#c8ecc9"}  # FES band (orange), dead band (green)
BAND_REDRAW_DEG = 0.01  # the FES band is redrawn when r_fesb moved by more than this
PLOT_SIZE_PX = 430
# No /favicon.ico request: it would carry no token and be refused (an error in the console).
NO_ICON = '{% block postamble %}<link rel="icon" href="data:,">{% endblock %}'


class Feed(Protocol):
    """What a page reads (from the server's thread) and what it tells."""

    def frame(self) -> Frame | None:
        """The latest snapshot and trail, None before the first tick."""

    def state_text(self) -> tuple[str, bool]:
        """What the session's state line says ("" while running) and whether Stop is over
        (pressed, or the session ended)."""

    def request_stop(self) -> None:
        """The operator pressed Stop."""

    def page_opened(self) -> None:
        """A browser page opened (its document was made)."""


@dataclass(frozen=True)
class PageSetup:
    """What a page needs that does not change during a session (SI units)."""

    title: str
    joints: tuple[str, ...]
    channels: tuple[str, ...]
    path: np.ndarray  # the reference path's points (rad, N × 2 [hip, knee], closed implicitly)
    r_db: float  # dead band radius (rad)
    r_fesb0: float  # initial FES band radius (rad): the axes leave room for it


def band_outline(path_deg: np.ndarray, r_deg: float) -> tuple[np.ndarray, np.ndarray]:
    """The band of radius r around the closed path: one quadrilateral per path segment, as
    one patch's x and y (the quadrilaterals separated by NaN: two arrays to send, not 2N).

    The controller's band is per joint (|ε_hip| ≤ r and |ε_knee| ≤ r) and ε lies along the
    path's normal n, so the band's edge is at p ± r·n/‖n‖∞ from each path point p."""
    ahead, behind = np.roll(path_deg, -1, axis=0), np.roll(path_deg, 1, axis=0)
    tangent = ahead - behind
    normal = np.column_stack([-tangent[:, 1], tangent[:, 0]])
    normal /= np.max(np.abs(normal), axis=1, keepdims=True)
    outer, inner = path_deg + r_deg * normal, path_deg - r_deg * normal
    outer_next, inner_next = np.roll(outer, -1, axis=0), np.roll(inner, -1, axis=0)
    gap = np.full(len(path_deg), np.nan)
    x = np.column_stack([outer[:, 0], outer_next[:, 0], inner_next[:, 0], inner[:, 0], gap])
    y = np.column_stack([outer[:, 1], outer_next[:, 1], inner_next[:, 1], inner[:, 1], gap])
    return x.ravel(), y.ravel()


class Page:
    """One browser page: its sources and widgets, `attach` to put them in the page's document,
    and `update` that redraws them from the feed (the document's periodic callback, in the
    server's thread)."""

    def __init__(self, setup: PageSetup, feed: Feed) -> None:
        """Build the page's models (in no document yet)."""
        self.setup, self.feed = setup, feed
        self._shown: Frame | None = None
        self._band_radius = np.nan  # the r_fesb (°) the FES band is drawn for
        self._path_deg = np.rad2deg(setup.path)
        joints = setup.joints
        closed = np.vstack([self._path_deg, self._path_deg[:1]])
        self.path = ColumnDataSource({"x": closed[:, 0], "y": closed[:, 1]})
        self.band = {"fes": ColumnDataSource({"x": [], "y": []}),
                     "dead": ColumnDataSource(self._band_data(np.rad2deg(setup.r_db)))}
        # Both legs' figures read these by column: the joints' names, ref_<joint> the
        # reference point.
        self.now = ColumnDataSource({c: [] for c in (*joints, *(f"ref_{j}" for j in joints))})
        self.trail = ColumnDataSource({j: [] for j in joints})
        self.readout = Div(text=tagged("hapc-clock", "waiting for the first tick…"),
                           width=420)
        self.state = Div(text=tagged("hapc-state", ""),
                         styles={"font-size": "18px", "font-weight": "bold"})
        self.fault = Div(text=tagged("hapc-fault", ""), visible=False,
                         styles={"color": "#c00000", "font-size": "30px", "font-weight": "bold"})
        self.stop = Button(label="Stop", button_type="danger", width=140, height=44,
                           css_classes=["hapc-stop"])
        self.stop.on_click(self._stop_pressed)
        self.root = self._layout()

    def attach(self, doc: Document) -> None:
        """Show the page in `doc` (a browser page's) and redraw it every UPDATE_MS."""
        doc.title = self.setup.title
        doc.template = NO_ICON
        doc.add_root(self.root)
        doc.add_periodic_callback(self.update, UPDATE_MS)
        self.feed.page_opened()

    def _layout(self):
        """Header (title, Stop, state), the fault line, the legs and the readout."""
        title = Div(text=f"<b>{html.escape(self.setup.title)}</b>",
                    styles={"font-size": "20px"})
        legs = [self._leg_figure(i) for i in range(len(LEGS))]
        return column(row(title, self.stop, self.state), self.fault, row(*legs, self.readout))

    def _leg_figure(self, leg: int):
        """The leg's hip–knee plane: the bands, the path, the trail, now and its reference.
        Glyphs are added as models (not with figure.line & co., which also make selection and
        muted copies): a third of the models, so a page costs the server a third."""
        extent = np.rad2deg(self.setup.r_fesb0) + RANGE_MARGIN_DEG
        low, high = self._path_deg.min(axis=0) - extent, self._path_deg.max(axis=0) + extent
        low[0] -= LEGEND_ROOM_DEG
        fig = figure(title=f"{LEGS[leg]} leg", width=PLOT_SIZE_PX, height=PLOT_SIZE_PX,
                     x_range=(low[0], high[0]), y_range=(low[1], high[1]),
                     x_axis_label="hip (°)", y_axis_label="knee (°)", tools="",
                     toolbar_location=None)
        hip, knee = (self.setup.joints[j] for j in JOINTS_OF_LEG[leg])
        drawn = [  # (legend label or None, source, glyph), in drawing order
            *((f"{'FES' if name == 'fes' else 'dead'} band", self.band[name],
               Patch(x="x", y="y", fill_color=BAND_COLOURS[name], line_color=BAND_COLOURS[name]))
              for name in ("fes", "dead")),  # the dead band over the FES band: opaque
            ("reference path", self.path, Line(x="x", y="y", line_color="#444444",
                                               line_width=2)),
            ("last second", self.trail, Line(x=hip, y=knee, line_color="#1f77b4", line_width=2,
                                             line_alpha=0.6)),
            (None, self.now, Segment(x0=hip, y0=knee, x1=f"ref_{hip}", y1=f"ref_{knee}",
                                     line_color="#d62728", line_dash="dashed")),
            ("reference point", self.now, Scatter(x=f"ref_{hip}", y=f"ref_{knee}",
                                                  marker="diamond", size=14,
                                                  fill_color="#ffffff", line_color="#d62728",
                                                  line_width=2)),
            ("now", self.now, Scatter(x=hip, y=knee, size=12, fill_color="#1f77b4",
                                      line_color="#0b3c61")),
        ]
        renderers = [(label, fig.add_glyph(source, glyph)) for label, source, glyph in drawn]
        if leg == 0:  # the legend on the first figure only (the second's would be the same)
            fig.add_layout(Legend(
                items=[LegendItem(label=label, renderers=[r]) for label, r in renderers
                       if label], location="top_left", background_fill_alpha=0.7,
                label_text_font_size="11px", spacing=0))
        return fig

    def _band_data(self, r_deg: float) -> dict:
        """The band of radius r_deg (°) as the patches' columns."""
        x, y = band_outline(self._path_deg, r_deg)
        return {"x": x, "y": y}

    @without_property_validation  # our values, of known types: a third less work
    def update(self) -> None:
        """Redraw from the feed's latest frame (if new) and the session's state line."""
        text, over = self.feed.state_text()
        self._set(self.state, "text", tagged("hapc-state", text))
        self._set(self.stop, "disabled", over)
        frame = self.feed.frame()
        if frame is None or frame is self._shown:
            return
        self._shown = frame
        s = frame.snapshot
        self._draw_legs(frame)
        self._draw_band(float(np.rad2deg(s.r_fesb)))
        self.readout.text = readout_html(s, self.setup.joints, self.setup.channels,
                                         self.setup.r_db)
        self._set(self.fault, "visible", s.faulted)
        if s.faulted:
            self._set(self.fault, "text", tagged(
                "hapc-fault", f"FAULT {s.status.fault_code}: {s.status.fault_message}"))

    @staticmethod
    def _set(model, name: str, value) -> None:
        """Set a property only when it changes (each change is a message to the browser)."""
        if getattr(model, name) != value:
            setattr(model, name, value)

    def _draw_legs(self, frame: Frame) -> None:
        """Each joint's position, reference point and trail, in degrees."""
        s, joints = frame.snapshot, self.setup.joints
        q, q_ref, trail = np.rad2deg(s.q), np.rad2deg(s.q_ref), np.rad2deg(frame.trail)
        now = {j: [q[i]] for i, j in enumerate(joints)}
        now.update({f"ref_{j}": [q_ref[i]] for i, j in enumerate(joints)})
        self.now.data = now
        self.trail.data = {j: trail[:, i] for i, j in enumerate(joints)}

    def _draw_band(self, r_deg: float) -> None:
        """Redraw the FES band when its radius moved by more than BAND_REDRAW_DEG."""
        if np.isfinite(r_deg) and not abs(r_deg - self._band_radius) < BAND_REDRAW_DEG:
            self._band_radius = r_deg
            self.band["fes"].data = self._band_data(r_deg)

    def _stop_pressed(self) -> None:
        """The Stop button (server thread): tell the feed, show its answer at once."""
        self.feed.request_stop()
        self.update()


class PageMaker:
    """The Bokeh application function: each browser page's document gets a `Page`. Building
    one is ~50 ms of Python, and serialising it the first time more, in the server's thread,
    which shares the GIL with the control loop: `prepare` (before the session's loop runs)
    pays the first-use costs and builds the first browser page's ahead of time."""

    def __init__(self, setup: PageSetup, feed: Feed) -> None:
        """Pages of `setup` fed by `feed`."""
        self.setup, self.feed = setup, feed
        self._ready: Page | None = None

    def prepare(self) -> None:
        """Build the next page now and serialise it once (in a document it then leaves)."""
        page = Page(self.setup, self.feed)
        doc = Document()
        doc.add_root(page.root)
        doc.to_json()
        doc.remove_root(page.root)
        self._ready = page

    def __call__(self, doc: Document) -> None:
        """Fill a browser page's document: with the page built ahead, else a new one."""
        page, self._ready = self._ready, None
        (page or Page(self.setup, self.feed)).attach(doc)
