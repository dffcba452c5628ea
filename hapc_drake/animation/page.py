"""animation.html's page: one self-contained HTML file (no remote script, style or font) whose
inline script draws the walker side-on on a canvas, frame by frame, from the run's frames
embedded as JSON (`recording.page_data`), with the clock, the behaviour and cycle, the
numbers, the legend and the playback controls as plain HTML around it. Every value in the JSON
is a whole multiple of its series' `scale` in SI units (m, s, N·m, rad); degrees and
microseconds appear only in what the page shows."""

import html
import json

STYLE = """
html, body { margin: 0; height: 100%; }
body { display: grid; grid-template-columns: minmax(0, 1fr) 310px;
  grid-template-rows: minmax(0, 1fr) auto; height: 100vh; background: #f6f6f2; color: #1d1d1d;
  font: 14px/1.35 system-ui, -apple-system, "Segoe UI", sans-serif; }
#stage { position: relative; min-height: 0; }
#view { position: absolute; inset: 0; width: 100%; height: 100%; display: block; }
#hud { position: absolute; left: 14px; top: 10px; pointer-events: none;
  background: rgba(246, 246, 242, 0.85); padding: 4px 8px; border-radius: 4px; }
#clock { font: 600 30px/1.15 ui-monospace, "DejaVu Sans Mono", monospace; }
#behaviour { font-weight: 600; }
#panel { grid-column: 2; grid-row: 1 / span 2; overflow: auto; padding: 10px 14px;
  background: #fff; border-left: 1px solid #ddd; }
#panel h1 { font-size: 16px; margin: 2px 0; }
#panel h2 { font-size: 13px; margin: 14px 0 4px; text-transform: uppercase; color: #555; }
#panel p { margin: 2px 0; color: #555; }
table { border-collapse: collapse; width: 100%; }
th { text-align: left; font-weight: normal; }
td { text-align: right; font-variant-numeric: tabular-nums; padding-left: 8px;
  white-space: nowrap; }
thead th { color: #555; font-size: 12px; text-align: right; }
.swatch { display: inline-block; width: 16px; height: 9px; border-radius: 2px;
  margin-right: 6px; vertical-align: middle; border: 1px solid rgba(0, 0, 0, 0.25); }
.dot { border-radius: 50%; width: 10px; height: 10px; }
#legend { padding: 0; margin: 0; }
#legend li { list-style: none; padding: 2px 0; }
#legend li[data-layer] { cursor: pointer; }
#legend li.off { opacity: 0.35; text-decoration: line-through; }
#controls { grid-column: 1; display: flex; gap: 10px; align-items: center; padding: 8px 12px;
  background: #fff; border-top: 1px solid #ddd; }
#play { font-size: 15px; min-width: 92px; padding: 4px 12px; cursor: pointer; }
#slider { flex: 1; min-width: 80px; }
#position { font-variant-numeric: tabular-nums; white-space: nowrap; }
"""

SCRIPT = r"""
"use strict";
(() => {
  const D = JSON.parse(document.getElementById("hapc-data").textContent);
  const $ = (id) => document.getElementById(id);
  const canvas = $("view");
  const ctx = canvas.getContext("2d");
  const FAR_ALPHA = 0.4;  // the leg behind
  const BELT_MARK_M = 0.2;  // between the belt's marks
  const times = D.time.values.map((v) => v * D.time.scale);
  const END = times[times.length - 1];
  const J = D.joints.length;
  const K = D.channels.length;
  const M = D.moving.length;
  const hidden = new Set();
  let t = times[0];
  let playing = true;
  let speed = 1;
  let last = null;
  let shown = -1;

  // A series' value (SI) at frame f, element i of n per frame; null where unknown.
  const at = (s, f, i, n) => {
    const v = s.values[f * n + i];
    return v === null ? null : v * s.scale;
  };
  const css = (c) => `rgba(${c.slice(0, 3).map((v) => Math.round(255 * v)).join(",")},` +
    `${c.length > 3 ? c[3] : 1})`;
  const signed = (v, digits) => (v === null ? "—" : (v < 0 ? "−" : "+") +
    Math.abs(v).toFixed(digits));
  const DEG = 180 / Math.PI;

  function frameAt(s) {  // the last frame at or before time s
    let lo = 0;
    let hi = times.length - 1;
    while (lo < hi) {
      const mid = (lo + hi + 1) >> 1;
      if (times[mid] <= s) lo = mid; else hi = mid - 1;
    }
    return lo;
  }

  function pointsAt(f) {  // every point's x, z (m) at frame f
    const p = D.base.values.slice();
    for (let j = 0; j < M; j++) {
      p[2 * D.moving[j]] = D.frames.values[2 * (f * M + j)];
      p[2 * D.moving[j] + 1] = D.frames.values[2 * (f * M + j) + 1];
    }
    return p.map((v) => (v === null ? NaN : v * D.base.scale));
  }

  function muscleColour(f, c) {  // grey when off, yellow at threshold to red at saturation
    const pw = at(D.pulse_width, f, c, K);
    if (!pw) return D.colours.off;
    const e = at(D.excitation, f, c, K) || 0;
    return D.colours.threshold.map((v, i) => v + e * (D.colours.saturation[i] - v));
  }

  function fit() {  // canvas pixels for the window; the walker's bounds in the middle
    const r = window.devicePixelRatio || 1;
    const w = Math.max(1, Math.round(canvas.clientWidth * r));
    const h = Math.max(1, Math.round(canvas.clientHeight * r));
    if (canvas.width !== w || canvas.height !== h) {
      canvas.width = w;
      canvas.height = h;
    }
    const [x0, x1, z0, z1] = D.bounds_m;
    const s = Math.min(w / (x1 - x0), h / (z1 - z0));
    return { s, x: (x) => w / 2 + s * (x - (x0 + x1) / 2),
      z: (z) => h / 2 - s * (z - (z0 + z1) / 2) };
  }

  function path(v, p, idx) {  // a path through points idx
    ctx.beginPath();
    idx.forEach((i, n) => {
      if (n) ctx.lineTo(v.x(p[2 * i]), v.z(p[2 * i + 1]));
      else ctx.moveTo(v.x(p[2 * i]), v.z(p[2 * i + 1]));
    });
  }

  function beltMarks(v, p, idx, f) {  // marks across the deck, moving with the belt
    const xs = idx.map((i) => p[2 * i]);
    const zs = idx.map((i) => p[2 * i + 1]);
    const travel = D.belt ? at(D.belt, f, 0, 1) || 0 : 0;
    const lo = Math.min(...xs);
    const first = lo + (((travel - lo) % BELT_MARK_M) + BELT_MARK_M) % BELT_MARK_M;
    ctx.strokeStyle = "rgba(255,255,255,0.55)";
    ctx.lineWidth = Math.max(1, 0.01 * v.s);
    ctx.beginPath();
    for (let x = first; x <= Math.max(...xs); x += BELT_MARK_M) {
      ctx.moveTo(v.x(x), v.z(Math.min(...zs)));
      ctx.lineTo(v.x(x), v.z(Math.max(...zs)));
    }
    ctx.stroke();
  }

  function draw(f) {
    const v = fit();
    const p = pointsAt(f);
    ctx.setTransform(1, 0, 0, 1, 0, 0);
    ctx.globalAlpha = 1;
    ctx.fillStyle = D.colours.background;
    ctx.fillRect(0, 0, canvas.width, canvas.height);
    ctx.lineCap = "round";
    ctx.lineJoin = "round";
    for (const sh of D.shapes) {
      if (hidden.has(sh.layer)) continue;
      ctx.globalAlpha = sh.side === D.far_side ? FAR_ALPHA : 1;
      const i = sh.points;
      if (sh.kind === "rod" || sh.kind === "line") {
        ctx.strokeStyle = css(sh.kind === "line" ? muscleColour(f, sh.channel) : sh.rgba);
        ctx.lineWidth = Math.max(sh.kind === "line" ? 3 : 1, sh.size_m * v.s);
        path(v, p, i);
        ctx.stroke();
      } else if (sh.kind === "disc" || sh.kind === "marker") {
        ctx.beginPath();
        ctx.arc(v.x(p[2 * i[0]]), v.z(p[2 * i[0] + 1]), Math.max(3, sh.size_m * v.s), 0,
          2 * Math.PI);
        ctx.fillStyle = css(sh.kind === "marker" ? D.colours.reference : sh.rgba);
        ctx.fill();
        if (sh.kind === "marker") {
          ctx.lineWidth = Math.max(1, 0.004 * v.s);
          ctx.strokeStyle = "#0b3d12";
          ctx.stroke();
        }
      } else if (sh.kind === "polygon") {
        path(v, p, i);
        ctx.closePath();
        ctx.fillStyle = css(sh.rgba);
        ctx.fill();
        if (sh.layer === "belt") beltMarks(v, p, i, f);
      }
    }
    ctx.globalAlpha = 1;
  }

  function texts(f) {
    $("clock").textContent = `${times[f].toFixed(2)} s`;
    const b = D.behaviour[f];
    $("behaviour").textContent = D.simulated
      ? `behaviour: ${D.behaviours[b]} (${b + 1} of ${D.behaviours.length})`
      : "behaviour: the subject's own (rig session)";
    const done = at(D.cycle, f, 0, 2);
    const cycle = done === null ? "—" : String(done + 1);
    $("cycle").textContent = `cycle ${cycle}` + (D.total_cycles ? ` of ${D.total_cycles}` : "") +
      " (right leg)";
    $("phase").textContent = D.legs.map((leg, i) => {
      const ph = at(D.phase, f, i, 2);
      return `${leg} leg ${ph === null ? "—" : D.phases[ph]}`;
    }).join(" · ");
    for (let j = 0; j < J; j++) {
      $(`tau-${j}`).textContent = `${signed(at(D.exo_torque, f, j, J), 1)} N·m`;
      const e = at(D.err, f, j, J);
      $(`err-${j}`).textContent = `${signed(e === null ? null : e * DEG, 1)}°`;
    }
    for (let c = 0; c < K; c++) {
      const pw = at(D.pulse_width, f, c, K);
      $(`pw-${c}`).textContent = pw === null ? "— µs" : `${Math.round(pw * 1e6)} µs`;
      $(`sw-${c}`).style.background = css(muscleColour(f, c));
    }
  }

  function render(force) {
    const f = frameAt(t);
    if (f !== shown || force) {
      draw(f);
      texts(f);
      shown = f;
    }
    $("slider").value = String(t);
    $("position").textContent = `${t.toFixed(1)} / ${END.toFixed(1)} s`;
  }

  function setPlaying(on) {
    if (on && t >= END) t = times[0];
    playing = on;
    last = null;
    $("play").textContent = on ? "❚❚ Pause" : "▶ Play";
    $("play").setAttribute("aria-pressed", String(on));
  }

  function loop(now) {
    if (playing && last !== null) {
      t = Math.min(END, t + ((now - last) / 1000) * speed);
      if (t >= END) setPlaying(false);
    }
    last = now;
    render(false);
    requestAnimationFrame(loop);
  }

  function step(n) {  // n frames on (or back), paused
    setPlaying(false);
    t = times[Math.max(0, Math.min(times.length - 1, frameAt(t) + n))];
  }

  const slider = $("slider");
  slider.min = String(times[0]);
  slider.max = String(END);
  slider.addEventListener("input", () => {
    t = Number(slider.value);
    render(false);
  });
  $("play").addEventListener("click", () => setPlaying(!playing));
  $("speed").addEventListener("change", (e) => { speed = Number(e.target.value); });
  document.addEventListener("keydown", (e) => {
    if (e.target.tagName === "SELECT") return;
    if (e.key === " ") setPlaying(!playing);
    else if (e.key === "ArrowRight" && e.target !== slider) step(1);
    else if (e.key === "ArrowLeft" && e.target !== slider) step(-1);
    else return;
    e.preventDefault();
  });
  for (const item of document.querySelectorAll("#legend li[data-layer]")) {
    item.addEventListener("click", () => {
      const layer = item.dataset.layer;
      if (hidden.has(layer)) hidden.delete(layer); else hidden.add(layer);
      item.classList.toggle("off", hidden.has(layer));
      render(true);
    });
  }
  window.addEventListener("resize", () => render(true));
  setPlaying(true);
  render(true);
  window.hapcReady = true;
  requestAnimationFrame(loop);
})();
"""


def _swatch(rgba, dot: bool = False) -> str:
    """A small coloured box (or dot) of an RGBA colour (0–1)."""
    r, g, b, *a = rgba
    colour = f"rgba({round(255 * r)},{round(255 * g)},{round(255 * b)},{a[0] if a else 1})"
    return f'<span class="swatch{" dot" if dot else ""}" style="background:{colour}"></span>'


def _legend_item(layer: str | None, swatches: str, text: str) -> str:
    """A legend line; one with a layer hides and shows that layer when clicked."""
    attribute = f' data-layer="{layer}" title="click: hide or show"' if layer else ""
    return f"<li{attribute}>{swatches}{html.escape(text)}</li>"


def legend_html(data: dict) -> str:
    """The legend of what the page draws, for the layers it has."""
    layers = {s["layer"]: s for s in reversed(data["shapes"])}  # each layer's first shape
    c = data["colours"]
    items = []
    if "bone" in layers:
        items.append(_legend_item("bone", _swatch(layers["bone"]["rgba"]),
                                  "the walker: pelvis, thighs, shanks, feet"))
    if "exo" in layers:
        items.append(_legend_item("exo", _swatch(layers["exo"]["rgba"]),
                                  "the H3 exoskeleton's links"))
    if "muscle" in layers:
        items.append(_legend_item(
            "muscle", _swatch(c["off"]) + _swatch(c["threshold"]) + _swatch(c["saturation"]),
            "muscles by stimulation: off (0 µs); threshold to saturation"))
    if "reference" in layers:
        items.append(_legend_item("reference", _swatch(c["reference"], dot=True),
                                  "reference point: the knee and ankle of the reference "
                                  "posture"))
    if "belt" in layers:
        items.append(_legend_item("belt", _swatch(layers["belt"]["rgba"]),
                                  "treadmill belt (marks move with the loaded foot)"))
    items.append(_legend_item(None, "", f"seen from the right: the {data['far_side']} leg, "
                              "behind, is faded"))
    return "\n".join(items)


def numbers_html(data: dict) -> str:
    """The tables of the numbers each frame shows (filled in by the script)."""
    joints = "".join(f'<tr><th>{html.escape(name)}</th><td id="tau-{j}"></td>'
                     f'<td id="err-{j}"></td></tr>' for j, name in enumerate(data["joints"]))
    channels = "".join(f'<tr><th><span class="swatch" id="sw-{c}"></span>{html.escape(name)}'
                       f'</th><td id="pw-{c}"></td></tr>'
                       for c, name in enumerate(data["channels"]))
    return ('<h2>H3 torque and error</h2><table id="joints"><thead><tr><th></th>'
            '<th>torque</th><th>ε = ref − q</th></tr></thead><tbody>' + joints +
            '</tbody></table><h2>Stimulation (pulse width)</h2><table id="channels"><tbody>'
            + (channels or '<tr><th>no channels</th></tr>') + "</tbody></table>")


def page_html(data: dict) -> str:
    """The whole page for a run's `data` (`recording.page_data`)."""
    title = html.escape(data["title"])
    embedded = json.dumps(data, separators=(",", ":"), allow_nan=False).replace("<", "\\u003c")
    speeds = "".join(f'<option value="{s}"{" selected" if s == 1 else ""}>{s:g}×</option>'
                     for s in (0.25, 0.5, 1, 2, 4))
    return f"""<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>{title}</title>
<style>{STYLE}</style>
</head>
<body>
<div id="stage">
<canvas id="view" role="img" aria-label="the walker seen from its right"></canvas>
<div id="hud"><div id="clock"></div><div id="behaviour"></div><div id="cycle"></div>
<div id="phase"></div></div>
</div>
<aside id="panel">
<h1>{title}</h1>
<p>{html.escape(data["subtitle"])}</p>
{numbers_html(data)}
<h2>Legend</h2>
<ul id="legend">
{legend_html(data)}
</ul>
<p>Space: play or pause; ← →: a frame back or on; click a legend line to hide it.</p>
</aside>
<div id="controls">
<button id="play" type="button" aria-pressed="true">Pause</button>
<input id="slider" type="range" step="any" value="0" aria-label="time (s)">
<span id="position"></span>
<label>speed <select id="speed">{speeds}</select></label>
</div>
<script type="application/json" id="hapc-data">{embedded}</script>
<script>{SCRIPT}</script>
</body>
</html>
"""
