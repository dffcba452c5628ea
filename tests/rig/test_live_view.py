"""The operator's live view of a rig session (hapc_drake.rig.live_view): what `publish` keeps is
what the page draws (expected numbers derived by hand from signals packed with the agents'
layouts), publish is cheap, the gate refuses every request without the session's token or
from a foreign Host; in headless Chromium the page's values change ≥ 5 times a second, Stop
calls the session back, `finish` and a fault show, with no console error; and
`hapc replay DIR --view` plays a short emulated session's folder through the same page."""

from __future__ import annotations

import http.client
import json
import re
import signal
import statistics
import subprocess
import sys
import threading
import time
import urllib.error
import urllib.request
from pathlib import Path

import numpy as np
import pytest
from bokeh.document import Document

from hapc_drake.agents.exo_controller import EXO_TELEMETRY
from hapc_drake.agents.fes_controller import fes_telemetry_layout
from hapc_drake.agents.gait_fsm import GAIT
from hapc_drake.agents.path_tracker import TRACKING
from hapc_drake.cli.main import main
from hapc_drake.config.scenario import load_scenario
from hapc_drake.results.ticks_csv import read_table
from hapc_drake.rig.live_view import GIL_SWITCH_S, STOPPING, LiveView
from hapc_drake.rig.view.page import TEXT_CHANGES_JS, Page, band_outline
from hapc_drake.rig.view.readout import joint_rows, muscle_rows
from hapc_drake.rig.view.replay import Playback, read_recording
from hapc_drake.rig.view.server import FIRST_PORT, PORT_TRIES, ViewServerError
from tests.helpers import CHROMIUM, needs_chromium, tolerant_rig_scenario

TIMEOUT_S = 20.0  # for anything a slow, busy machine may take long to do
ENDED = "stopped: safe state reached (operator stop), Ll_stop sent"


@pytest.fixture(scope="module")
def rig():
    """The emulated rig scenario (4 channels: quadriceps_r, hamstrings_r, quadriceps_l,
    hamstrings_l)."""
    return load_scenario("rig_emulated")


def tick_signals(k: int, shift: float = 0.0) -> dict[str, np.ndarray]:
    """One tick's signals, packed with the agents' layouts (every value chosen by hand; the
    expected snapshot is derived from them in the tests); `shift` moves the joints."""
    fes = fes_telemetry_layout(k)
    return {
        "tracking": TRACKING.pack(ref=np.array([0.10, 0.50, -0.20, 0.30]) + shift,
                                  err=[0.01, -0.02, 0.03, -0.04], progress=[0.2, 0.7],
                                  valid=1.0),
        "gait": GAIT.pack(phase=[1.0, 0.0], cycle=[3.0, 2.0]),  # right swing, left stance
        "exo.telemetry": EXO_TELEMETRY.pack(stiffness=100.0 + 10.0 * np.arange(8)),
        "fes.telemetry": fes.pack(gamma=[0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8]),
        "fes.fitness": np.array([0.9, 0.8, 0.7, 0.6]),
        "r_fesb": np.array([0.08]),
        "exo.torque": np.array([1.0, -2.0, 3.0, -4.0]),
        "fes.pulse_width": np.array([100.0, 200.0, 300.0, 400.0]),
        "fes.delivered": np.zeros(k), "exo.torque_measured": np.zeros(4),
        "rig.exo_torque_sent": np.zeros(4),
    }


def status(ticks: int = 17, fault: str = "none", message: str = "") -> dict:
    """A session's status dict."""
    return {"late_ticks": 2, "ticks": ticks, "fault_code": fault, "fault_message": message,
            "devices": {"exo": "ok", "stimulator": "ok"}}


# --- unit: what publish keeps is what the page draws -----------------------------------------


def test_publish_then_the_snapshot_holds_the_published_values(rig):
    view = LiveView(rig)
    assert view.frame() is None  # nothing published yet
    signals = tick_signals(4)
    view.publish(1.23, signals, status())
    for value in signals.values():
        value[:] = -99.0  # publish copied: the loop may reuse its arrays
    s = view.frame().snapshot
    assert s.time_s == 1.23
    np.testing.assert_allclose(s.q, [0.09, 0.52, -0.23, 0.34])  # q = q_ref − ε
    np.testing.assert_allclose(s.q_ref, [0.10, 0.50, -0.20, 0.30])
    np.testing.assert_allclose(s.err, [0.01, -0.02, 0.03, -0.04])
    np.testing.assert_allclose(s.exo_torque, [1.0, -2.0, 3.0, -4.0])
    # K phase-major [stance × 4, swing × 4] = 100..170: the right leg's joints (0, 1) in swing
    # take entries 4, 5; the left's (2, 3) in stance entries 2, 3.
    np.testing.assert_allclose(s.stiffness, [140.0, 150.0, 120.0, 130.0])
    # γ [stance (4 channels), swing (4)]: the right channels in swing, the left in stance.
    np.testing.assert_allclose(s.gamma, [0.5, 0.6, 0.3, 0.4])
    np.testing.assert_allclose(s.pulse_width, [100.0, 200.0, 300.0, 400.0])
    np.testing.assert_allclose(s.fitness, [0.9, 0.8, 0.7, 0.6])
    assert s.r_fesb == 0.08 and s.cycles.tolist() == [3.0, 2.0]
    assert (s.status.late_ticks, s.status.ticks, s.faulted) == (2, 17, False)
    assert s.status.devices == {"exo": "ok", "stimulator": "ok"}


def test_the_page_draws_the_snapshot_in_degrees_and_shows_a_fault(rig):
    view = LiveView(rig)
    page = Page(view.setup, view)
    page.attach(Document())
    page.update()  # before any tick: nothing drawn, no error
    assert page.now.data["right_hip"] == []
    for n in range(3):
        view.publish(0.01 * n, tick_signals(4, shift=0.01 * n), status(ticks=n + 1))
    page.update()
    deg = np.rad2deg
    # The right leg: hip q = 0.09 + 0.02, knee 0.52 + 0.02 (the third tick's shift), in degrees.
    assert page.now.data["right_hip"][0] == pytest.approx(deg(0.11))
    assert page.now.data["ref_right_knee"][0] == pytest.approx(deg(0.52))
    np.testing.assert_allclose(page.trail.data["left_hip"], deg([-0.23, -0.22, -0.21]))
    s = view.frame().snapshot
    # ε = 0.01, −0.02, 0.03, −0.04 rad in degrees; K and γ of each leg's phase (see above).
    assert joint_rows(s, view.setup.joints) == [
        ["right_hip", "0.57", "1.00", "140.0"], ["right_knee", "-1.15", "-2.00", "150.0"],
        ["left_hip", "1.72", "3.00", "120.0"], ["left_knee", "-2.29", "-4.00", "130.0"]]
    assert muscle_rows(s, view.setup.channels) == [
        ["quadriceps_r", "100", "0.500", "0.900"], ["hamstrings_r", "200", "0.600", "0.800"],
        ["quadriceps_l", "300", "0.300", "0.700"], ["hamstrings_l", "400", "0.400", "0.600"]]
    text = page.readout.text
    assert '<span class="hapc-clock">t 0.02 s</span>' in text and "-1.15" in text
    assert "right 3, left 2" in text and "late ticks 2" in text and "exo: ok" in text
    assert "r_fesb 4.58°" in text  # 0.08 rad
    assert not page.fault.visible
    view.publish(0.03, tick_signals(4), status(fault="stale_exo", message="no exo status"))
    page.update()
    assert page.fault.visible and "FAULT stale_exo: no exo status" in page.fault.text


def test_the_bands_are_at_r_along_each_joint_and_r_sqrt2_where_the_path_is_diagonal():
    # A square path, corners at (±10, ±10), points along the edges counter-clockwise: on an
    # axis-aligned edge the band's edge lies r from the path along the normal (‖n‖∞ = 1).
    edge = np.linspace(-10.0, 10.0, 5)[:-1]
    path = np.vstack([np.column_stack([edge, np.full(4, -10.0)]),
                      np.column_stack([np.full(4, 10.0), edge]),
                      np.column_stack([-edge, np.full(4, 10.0)]),
                      np.column_stack([np.full(4, -10.0), -edge])])
    x, y = band_outline(path, 2.0)
    quads_x, quads_y = x.reshape(len(path), 5), y.reshape(len(path), 5)  # 4 corners, NaN
    assert np.isnan(quads_x[:, 4]).all() and np.isfinite(quads_x[:, :4]).all()
    # The point (−5, −10) on the lower edge: its band spans knee −12 to −8 at hip −5.
    assert sorted(quads_y[1, [0, 3]]) == [-12.0, -8.0] and (quads_x[1, [0, 3]] == -5.0).all()
    # On a 45° path the per-joint band reaches r·√2 from the path.
    diagonal = np.column_stack([np.arange(6.0), np.arange(6.0)])
    x, y = band_outline(np.vstack([diagonal, diagonal[::-1] + [0.0, 100.0]]), 1.0)
    assert np.hypot(x[2 * 5] - 2.0, y[2 * 5] - 2.0) == pytest.approx(np.sqrt(2.0))


def test_publish_costs_a_few_microseconds(rig):
    view = LiveView(rig)
    signals, state = tick_signals(4), status()
    costs = []
    for n in range(3000):
        start = time.perf_counter()
        view.publish(0.01 * n, signals, state)
        costs.append(time.perf_counter() - start)
    median_us = 1e6 * statistics.median(costs)
    print(f"publish: median {median_us:.1f} µs over {len(costs)} calls")
    assert median_us < 100.0  # ~6 µs measured; generous for a busy machine


def test_stop_calls_the_session_once_and_says_a_failure(rig):
    view = LiveView(rig)
    view.request_stop()  # no callback registered: said, not silent
    assert "registered no stop" in view.state_text()[0]
    calls = []
    view.on_stop(lambda: calls.append(1))
    view.request_stop()
    view.request_stop()
    assert calls == [1] and view.state_text() == (STOPPING, True)
    view.finish(ENDED)
    assert view.state_text() == (ENDED, True)
    failing = LiveView(rig)
    failing.on_stop(lambda: 1 / 0)
    failing.request_stop()
    text, over = failing.state_text()
    assert "Stop failed (ZeroDivisionError" in text and not over  # pressing again retries


# --- the gate: the token and the Host ---------------------------------------------------------


def get(url: str, headers: dict | None = None) -> tuple[int, str]:
    """Status and body of a GET (urllib: an HTTPError's status too)."""
    try:
        with urllib.request.urlopen(urllib.request.Request(url, headers=headers or {}),
                                    timeout=TIMEOUT_S) as response:
            return response.status, response.read().decode("utf-8", "replace")
    except urllib.error.HTTPError as err:
        return err.code, err.read().decode("utf-8", "replace")


def websocket_handshake(port: int, path: str, origin: str) -> int:
    """The status of a websocket upgrade request (101 when accepted)."""
    connection = http.client.HTTPConnection("127.0.0.1", port, timeout=TIMEOUT_S)
    try:
        connection.request("GET", path, headers={
            "Upgrade": "websocket", "Connection": "Upgrade", "Origin": origin,
            "Sec-WebSocket-Key": "dGhlIHNhbXBsZSBub25jZQ==", "Sec-WebSocket-Version": "13",
            "Sec-WebSocket-Protocol": "bokeh, x"})
        return connection.getresponse().status
    finally:
        connection.close()


def test_every_request_without_the_token_or_from_another_host_is_refused(rig):
    view = LiveView(rig, port=0)
    switch = sys.getswitchinterval()
    view.start()
    try:
        assert sys.getswitchinterval() == min(switch, GIL_SWITCH_S)  # restored on close
        assert view.scheduling.startswith(("SCHED_FIFO", "normal ("))
        url = view.url
        base, token = url.split("?token=")
        assert re.fullmatch(r"http://127\.0\.0\.1:\d+/", base) and len(token) >= 32
        code, page = get(url)
        assert code == 200 and "HAPC rig — rig_emulated" in page
        code, text = get(base)
        assert code == 403 and "needs the session's token" in text
        assert get(f"{base}?token={token}x")[0] == 403
        assert get(f"{base}?token={token}&token={token}")[0] == 403
        assert get(url, {"Host": f"evil.example:{view._server.port}"})[0] == 403
        # BokehJS itself comes with the token; without it, refused too.
        script = re.search(r'src="(/static/js/bokeh\.min\.js\?[^"]+)"', page).group(1)
        assert "token=" in script
        assert get(base.rstrip("/") + script.replace("&amp;", "&"))[0] == 200
        assert get(base + "static/js/bokeh.min.js")[0] == 403
        assert get(base + "favicon.ico")[0] == 403
        port, origin = view._server.port, base.rstrip("/")
        assert websocket_handshake(port, "/ws", origin) == 403
        assert websocket_handshake(port, f"/ws?token={token}", "http://evil.example") == 403
    finally:
        view.close()
        view.close()  # idempotent
    assert sys.getswitchinterval() == switch
    with pytest.raises(urllib.error.URLError):
        urllib.request.urlopen(url, timeout=5)


def test_the_port_is_the_first_free_one_from_7100_and_a_taken_one_is_said(rig):
    first, second = LiveView(rig), LiveView(rig)
    first.start()
    try:
        second.start()
        try:
            ports = (first._server.port, second._server.port)
            assert all(FIRST_PORT <= p < FIRST_PORT + PORT_TRIES for p in ports)
            assert ports[0] != ports[1]
            taken = LiveView(rig, port=ports[0])
            with pytest.raises(ViewServerError, match=rf"cannot listen on 127\.0\.0\.1:"
                               rf"{ports[0]}.*give another port, or 0"):
                taken.start()
        finally:
            second.close()
    finally:
        first.close()
    with pytest.raises(ViewServerError, match="no URL before start"):
        _ = LiveView(rig).url


# --- in the browser ---------------------------------------------------------------------------


@pytest.fixture(scope="module")
def browser():
    """Headless Chromium driven by playwright (the system's browser: nothing downloaded)."""
    if CHROMIUM is None:
        pytest.skip("no Chromium found (Debian: apt-get install chromium)")
    sync_api = pytest.importorskip("playwright.sync_api",
                                   reason="playwright is not installed (pip install -e .[test])")
    with sync_api.sync_playwright() as p:
        chromium = p.chromium.launch(executable_path=CHROMIUM, args=["--no-sandbox"])
        yield chromium
        chromium.close()


class Console:
    """A page's console errors and uncaught exceptions."""

    def __init__(self, page) -> None:
        self.errors: list[str] = []
        page.on("console", lambda m: self.errors.append(m.text) if m.type == "error" else None)
        page.on("pageerror", lambda e: self.errors.append(f"uncaught: {e}"))


def shown(page, css_class: str) -> str:
    """The text of the page's span of `css_class` (inside Bokeh's shadow roots)."""
    return page.locator(f".{css_class}").inner_text(timeout=TIMEOUT_S * 1e3)


def wait_for_text(page, css_class: str, pattern: str) -> str:
    """Poll the span's text until it matches `pattern`; its last text either way."""
    deadline = time.monotonic() + TIMEOUT_S
    text = ""
    while time.monotonic() < deadline:
        text = shown(page, css_class)
        if re.search(pattern, text):
            break
        time.sleep(0.1)
    return text


def updates_per_second(page, css_class: str, seconds: float = 2.0) -> float:
    """How often the span's text changes per second (the document's updates reaching the
    page)."""
    changes = page.evaluate(TEXT_CHANGES_JS, [css_class, seconds * 1e3])
    return changes / seconds


class Publisher:
    """A thread publishing changing ticks at 100 Hz, latching a fault once Stop was pressed
    (as the session does: operator_stop)."""

    def __init__(self, view: LiveView) -> None:
        self.view, self.stopped, self.done = view, threading.Event(), threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        n = 0
        while not self.done.is_set():
            fault = ("operator_stop", "operator stop (Stop)") if self.stopped.is_set() \
                else ("none", "")
            self.view.publish(0.01 * n, tick_signals(4, shift=0.1 * np.sin(0.05 * n)),
                              status(n + 1, *fault))
            n += 1
            time.sleep(0.01)


@needs_chromium
def test_the_page_changes_stops_and_says_how_the_session_ended(rig, browser):
    view = LiveView(rig, port=0, devices={"exo": "emulated", "stimulator": "emulated"})
    publisher = Publisher(view)
    view.on_stop(publisher.stopped.set)
    view.start()
    publisher.thread.start()
    page = browser.new_page()
    console = Console(page)
    try:
        page.goto(view.url, timeout=TIMEOUT_S * 1e3)
        first = wait_for_text(page, "hapc-clock", r"^t \d")
        time.sleep(0.5)
        assert re.match(r"t \d+\.\d\d s$", first) and shown(page, "hapc-clock") != first
        rate = updates_per_second(page, "hapc-clock")
        print(f"live view: {rate:.1f} updates/s reached the page")
        assert rate >= 5.0  # 10/s by design; a busy 2-core machine may lose a few
        assert "right 3, left 2" in shown(page, "hapc-status")
        assert shown(page, "hapc-joints").count("right_hip") == 1
        page.locator(".hapc-stop button").click(timeout=TIMEOUT_S * 1e3)
        assert publisher.stopped.wait(TIMEOUT_S)  # on_stop was called
        assert wait_for_text(page, "hapc-state", STOPPING) == STOPPING
        assert "operator_stop" in wait_for_text(page, "hapc-fault", "operator_stop")
        assert page.locator(".hapc-stop button").is_disabled()
        view.finish(ENDED)
        assert wait_for_text(page, "hapc-state", "safe state") == ENDED
    finally:
        publisher.done.set()
        page.close()
        view.close()
    assert console.errors == []


# --- hapc replay DIR --view -------------------------------------------------------------------


@pytest.fixture(scope="module")
def session_folder(tmp_path_factory) -> Path:
    """A 3 s emulated rig session's folder (a stall of this machine must not end it)."""
    out = tmp_path_factory.mktemp("live_view") / "session"
    code = main(["rig", str(tolerant_rig_scenario(out.parent)), "--duration", "3", "--out",
                 str(out), "--quiet", "--no-animation"])
    summary = out / "summary.json"
    assert code == 0, summary.read_text() if summary.is_file() else "no summary.json"
    return out


def test_replay_view_says_what_is_missing(tmp_path, capsys):
    assert main(["replay", str(tmp_path / "nowhere"), "--view"]) == 2
    assert "not a folder" in capsys.readouterr().err
    assert main(["replay", str(tmp_path), "--view"]) == 2
    assert "has no ticks.csv" in capsys.readouterr().err
    assert main(["replay", str(tmp_path), "--speed", "2"]) == 2
    assert "--speed: only with --view" in capsys.readouterr().err
    assert main(["replay", str(tmp_path), "--view", "--speed", "0"]) == 2  # argparse's range
    assert "--speed" in capsys.readouterr().err


def test_replay_rows_are_the_session_s_ticks(session_folder):
    recording = read_recording(session_folder)
    _, columns, rows = read_table(session_folder / "ticks.csv")
    playback = Playback(recording, LiveView(recording.loaded))
    row = rows // 2
    s = playback.snapshot(row)
    assert s.time_s == pytest.approx(float(columns["time"][row]))
    assert np.rad2deg(s.q[3]) == pytest.approx(float(columns["q_left_knee"][row]), abs=1e-4)
    phase = columns["phase_right"][row]
    assert s.stiffness[0] == pytest.approx(float(columns[f"K_right_hip_{phase}"][row]))
    assert s.pulse_width[1] == pytest.approx(float(columns["pw_hamstrings_r"][row]))
    assert s.status.ticks == int(columns["tick"][row]) and s.status.fault_code == "none"


@needs_chromium
def test_replay_view_serves_the_page_and_its_values_change(session_folder, browser):
    process = subprocess.Popen([sys.executable, "-m", "hapc_drake.cli", "replay",
                                str(session_folder), "--view", "--port", "0", "--speed", "0.5"],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    page = browser.new_page()
    console = Console(page)
    try:
        line = process.stdout.readline()
        url = re.search(r"http://127\.0\.0\.1:\d+/\?token=\S+", line)
        assert url, (line, process.stderr.read() if process.poll() is not None else "")
        page.goto(url.group(0), timeout=TIMEOUT_S * 1e3)
        first = wait_for_text(page, "hapc-clock", r"^t \d")
        time.sleep(0.5)
        assert re.match(r"t \d", first) and shown(page, "hapc-clock") != first
        # 3 s at half speed: it ends, and says so, on its last tick.
        assert re.search(r"replay finished at t = \d+\.\d\d s",
                         wait_for_text(page, "hapc-state", "finished"))
    finally:
        page.close()
        process.send_signal(signal.SIGINT)
        stdout, stderr = process.communicate(timeout=TIMEOUT_S)
    assert process.returncode == 0 and "stopped serving" in stdout, stderr
    assert console.errors == []


# --- a real emulated session ------------------------------------------------------------------


def test_stop_in_the_page_brings_a_rig_session_to_its_safe_state(tmp_path, browser):
    """`hapc rig` on the emulators prints the view's URL; in headless Chromium the clock runs,
    Stop ends the session in the safe state with Ll_stop sent (exit code 3, the operator's
    stop), the page says so, and it logged no console error. The scenario tolerates this
    machine's own stalls (helpers.tolerant_rig_scenario): the test is about the Stop."""
    out = tmp_path / "session"
    process = subprocess.Popen(
        [sys.executable, "-m", "hapc_drake.cli", "rig", str(tolerant_rig_scenario(tmp_path)),
         "--duration", "60", "--out", str(out), "--no-animation", "--quiet"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    page = browser.new_page()
    console = Console(page)
    try:
        url = None
        for line in process.stdout:  # the URL line is flushed as soon as the view listens
            found = re.search(r"live view: (http://127\.0\.0\.1:\d+/\?token=\S+)", line)
            if found:
                url = found.group(1)
                break
        assert url, "no live view URL printed"
        page.goto(url, timeout=TIMEOUT_S * 1e3)
        first = wait_for_text(page, "hapc-clock", r"^t \d")
        assert wait_for_text(page, "hapc-clock", r"^t \d") != first or \
            wait_for_text(page, "hapc-clock", r"^t [1-9]") != first  # the clock runs
        page.locator(".hapc-stop button").click()
        ended = wait_for_text(page, "hapc-state", "safe state")
        assert "operator_stop" in ended and "Ll_stop done" in ended, ended
    finally:
        page.close()
        if process.poll() is None:
            process.send_signal(signal.SIGINT)
        rest, stderr = process.communicate(timeout=120)
    assert process.returncode == 3, stderr
    summary = json.loads((out / "summary.json").read_text())
    fault = summary["rig"]["faults"][0]
    assert fault["code"] == "operator_stop" and "Stop" in fault["message"]
    assert fault["actions"] == ["no further pulses, Ll_stop sent", "exo motor-stopped"]
    assert [s["step"] for s in summary["rig"]["shutdown"]][0] == "Ll_stop"
    assert console.errors == []
