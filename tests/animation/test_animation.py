"""Every run in the browser: `hapc simulate` writes animation.html, one self-contained page
(no remote script, style or URL) under 3 MB for the 64-cycle run, whose frames are the run's
ticks at 25 Hz — the reference point where the reference posture puts the knee and ankle
(derived by hand from ticks.csv), the muscles' colours their excitation — and that headless
Chromium renders without a console error: the walker framed side-on, the muscles over the
exo links, a clock that advances, the behaviour and cycle, the exo torques and pulse widths of
the tick shown, a legend, play/pause and a slider that seeks; the treadmill's belt and a rig
session's ticks too. No server is left running, no display is needed; --no-animation writes
none; `hapc replay DIR` serves it; every command that writes a results folder takes
--no-animation. (How fast it opens: benchmarks/animation_open.py.)"""

import base64
import contextlib
import dataclasses
import io
import json
import os
import re
import signal
import subprocess
import sys
import urllib.error
import urllib.request
from pathlib import Path

import numpy as np
import pytest
from pydrake.common.yaml import yaml_load

from hapc_drake.animation import ANIMATION_FILE
from hapc_drake.animation.recording import belt_travel, frame_step, write_animation
from hapc_drake.animation.scene import SATURATION_RGB, THRESHOLD_RGB
from hapc_drake.cli.main import build_parser, main
from hapc_drake.config.scenario import load_scenario
from hapc_drake.results.ticks_csv import read_table, ticks_from_csv
from tests.helpers import CHROMIUM

TICKS_PER_FRAME = 4  # 100 Hz ticks, 25 Hz frames
MAX_BYTES = 3e6  # the 64-cycle run's page
TIMEOUT_MS = 20_000  # for anything a slow, busy machine may take long to do in the browser
BACKGROUND = np.array([246, 246, 242])


def listening_ports() -> set[int]:
    """The TCP ports this process listens on (Linux: its socket inodes in /proc/net/tcp*)."""
    inodes = set()
    for fd in Path("/proc/self/fd").iterdir():
        try:
            target = os.readlink(fd)
        except OSError:
            continue
        if target.startswith("socket:["):
            inodes.add(target[8:-1])
    ports = set()
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        for line in Path(table).read_text().splitlines()[1:]:
            fields = line.split()
            if fields[3] == "0A" and fields[9] in inodes:  # 0A: LISTEN
                ports.add(int(fields[1].rsplit(":", 1)[1], 16))
    return ports


def simulated(out: Path, *args: str) -> str:
    """Run `hapc simulate ARGS --out OUT --quiet` with no display; what it printed."""
    display = os.environ.pop("DISPLAY", None)
    try:
        printed = io.StringIO()
        with contextlib.redirect_stdout(printed):
            assert main(["simulate", *args, "--out", str(out), "--quiet"]) == 0
    finally:
        if display is not None:
            os.environ["DISPLAY"] = display
    return printed.getvalue()


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """The whole 64-cycle `hapc simulate high_low_error`: its folder, output and the ports this
    process listened on before and after."""
    out = tmp_path_factory.mktemp("animation") / "run"
    before = listening_ports()
    printed = simulated(out, "high_low_error")
    return out, printed, before, listening_ports()


@pytest.fixture(scope="module")
def treadmill(tmp_path_factory):
    """A 2 s `hapc simulate treadmill_walking`'s folder."""
    out = tmp_path_factory.mktemp("animation") / "treadmill"
    simulated(out, "treadmill_walking", "--duration", "2")
    return out


def page_data(folder: Path) -> dict:
    """The frames and words a folder's animation.html embeds."""
    html = (folder / ANIMATION_FILE).read_text(encoding="utf-8")
    found = re.search(r'<script type="application/json" id="hapc-data">(.*?)</script>', html,
                      re.DOTALL)
    return json.loads(found.group(1))


def values(series: dict) -> np.ndarray:
    """A page series in SI units (NaN where null)."""
    return np.array([np.nan if v is None else v for v in series["values"]]) * series["scale"]


def point_track(data: dict, index: int) -> np.ndarray:
    """A scene point's world x, z (m) at every frame."""
    moving = data["moving"]
    if index not in moving:
        return np.tile(values(data["base"]).reshape(-1, 2)[index], (len(data["time"]["values"]),
                                                                     1))
    frames = values(data["frames"]).reshape(len(data["time"]["values"]), len(moving), 2)
    return frames[:, moving.index(index)]


def shape(data: dict, name: str) -> dict:
    """The page's shape of that name."""
    (found,) = [s for s in data["shapes"] if s["name"] == name]
    return found


def test_the_file_is_small_and_written_in_time_with_no_server_left(run):
    out, printed, before, after = run
    file = out / ANIMATION_FILE
    assert file.is_file()
    assert after == before  # nothing listens
    said = re.search(r"wrote results in ([\d.]+) s, animation.html in ([\d.]+) s "
                     r"\(([\d.]+) MB\)", printed)
    assert said, printed
    assert float(said.group(2)) <= float(said.group(1))  # at most doubles the writing
    assert float(said.group(3)) == pytest.approx(file.stat().st_size / 1e6, abs=0.06)
    assert "animation.html" in printed.split("results:")[1]  # listed with the folder's files
    assert file.stat().st_size < MAX_BYTES, file.stat().st_size  # the 64 cycles, 70 s


def test_the_file_is_self_contained(run):
    html = (run[0] / ANIMATION_FILE).read_text(encoding="utf-8")
    assert not re.search(r"<script[^>]*\bsrc\s*=", html, re.IGNORECASE)  # scripts inlined
    assert not re.search(r"<link\b|@import|url\(", html, re.IGNORECASE)  # nothing to fetch
    assert not re.search(r"\b(https?|wss?):", html)  # no address at all


def test_the_frames_are_the_run(run):
    """Frames every 4th tick; the reference point at the knee and ankle of the reference
    posture, by hand from ticks.csv's q_ref and the model's segment lengths; the muscles'
    excitation from their pulse widths; muscles drawn over the exo links."""
    out = run[0]
    data = page_data(out)
    _, columns, rows = read_table(out / "ticks.csv")
    frames = np.arange(0, rows, TICKS_PER_FRAME)
    time_s = np.array(columns["time"], dtype=float)
    np.testing.assert_allclose(values(data["time"]), time_s[frames], atol=1e-3)
    assert data["total_cycles"] == 64 and data["behaviours"] == ["high_error", "low_error"]
    # The plant's own visual geometry: every segment of the leg and the H3's links.
    names = {s["name"] for s in data["shapes"]}
    assert {f"{b}_{s}_visual" for b in ("femur", "tibia", "foot", "exo_thigh", "exo_shank")
            for s in "rl"} | {"pelvis_visual"} <= names
    # Reference point: pelvis 1 m up; OpenSim's frame (x forward, y up) is the world's x, z;
    # hip centre, knee offset in the femur and ankle in the tibia scaled by height / 1.80 m;
    # the hip turns the femur by q_hip, the knee the tibia back.
    subject = yaml_load(filename=str(out / "subject.yaml"))
    s = subject["height_m"] / 1.80
    for leg in ("right", "left"):
        hip = np.deg2rad(np.array(columns[f"q_ref_{leg}_hip"], dtype=float)[frames])
        knee = np.deg2rad(np.array(columns[f"q_ref_{leg}_knee"], dtype=float)[frames])
        centre = np.array([-0.0707, -0.0661]) * s
        knee_x = centre[0] - 0.0045 * s * np.cos(hip) + 0.39582 * s * np.sin(hip)
        knee_y = centre[1] - 0.0045 * s * np.sin(hip) - 0.39582 * s * np.cos(hip)
        shank = hip - knee
        ankle_x, ankle_y = knee_x + 0.43 * s * np.sin(shank), knee_y - 0.43 * s * np.cos(shank)
        for joint, x, y in (("knee", knee_x, knee_y), ("ankle", ankle_x, ankle_y)):
            (index,) = shape(data, f"reference {leg} {joint}")["points"]
            np.testing.assert_allclose(point_track(data, index), np.column_stack([x, 1.0 + y]),
                                       atol=0.6e-3)  # rounded to 1 mm
    # Excitation (the muscles' colour): (pw − u_thr)/(u_sat − u_thr) in [0, 1], to 1 %.
    k = len(data["channels"])
    pw = values(data["pulse_width"]).reshape(-1, k) * 1e6
    excitation = values(data["excitation"]).reshape(-1, k)
    for c, channel in enumerate(data["channels"]):
        muscle = subject["muscles"][channel]
        logged = np.array(columns[f"pw_{channel}"], dtype=float)[frames]
        np.testing.assert_allclose(pw[:, c], logged, atol=0.5)
        expected = np.clip((logged - muscle["u_thr_us"])
                           / (muscle["u_sat_us"] - muscle["u_thr_us"]), 0.0, 1.0)
        np.testing.assert_allclose(excitation[:, c], expected, atol=0.0051)
    assert (pw > 0).sum() > 100
    assert data["colours"]["threshold"] == THRESHOLD_RGB.tolist()
    assert data["colours"]["saturation"] == SATURATION_RGB.tolist()
    # Drawing order: on each side the muscles after the segments and the H3's links.
    for side in ("right", "left"):
        order = [sh["layer"] for sh in data["shapes"] if sh["side"] == side]
        assert max(order.index("bone"), order.index("exo")) < order.index("muscle")


# --- in the browser ---------------------------------------------------------------------------


@pytest.fixture(scope="module")
def browser():
    """Headless Chromium driven by playwright (the system's browser: nothing downloaded), every
    host but this one unresolvable (the page must work offline)."""
    if CHROMIUM is None:
        pytest.skip("no Chromium found (Debian: apt-get install chromium)")
    sync_api = pytest.importorskip("playwright.sync_api",
                                   reason="playwright is not installed (pip install -e .[test])")
    with sync_api.sync_playwright() as p:
        chromium = p.chromium.launch(executable_path=CHROMIUM, args=[
            "--no-sandbox", "--host-resolver-rules=MAP * ~NOTFOUND"])
        yield chromium
        chromium.close()


@contextlib.contextmanager
def opened(browser, folder: Path):
    """A page showing the folder's animation.html, once it has drawn; its console errors and
    uncaught exceptions must stay none."""
    page = browser.new_page(viewport={"width": 1280, "height": 720})
    errors: list[str] = []
    page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda e: errors.append(f"uncaught: {e}"))
    page.set_default_timeout(TIMEOUT_MS)
    try:
        page.goto((folder / ANIMATION_FILE).resolve().as_uri())
        page.wait_for_function("window.hapcReady === true")
        yield page
        assert errors == []
    finally:
        page.close()


def clock(page) -> float:
    """The time (s) the page's clock shows."""
    text = page.inner_text("#clock")
    assert re.fullmatch(r"\d+\.\d\d s", text), text
    return float(text[:-2])


def number(text: str, unit: str) -> float:
    """A number the page shows with its unit ("−1.5 N·m", "+2.0°", "230 µs")."""
    assert text.endswith(unit), (text, unit)
    assert re.fullmatch(r"[+−]?\d+(\.\d)?", text[:-len(unit)]), text
    return float(text[:-len(unit)].replace("−", "-"))


def paused(page) -> None:
    """Press pause (the page plays when it opens)."""
    assert page.inner_text("#play").endswith("Pause")
    page.click("#play")
    assert page.inner_text("#play").endswith("Play")


def seek(page, time_s: float) -> None:
    """Move the slider to `time_s` as a drag does (its input event)."""
    page.evaluate("""(t) => { const s = document.getElementById("slider"); s.value = t;
                     s.dispatchEvent(new Event("input")); }""", time_s)


def picture(page) -> np.ndarray:
    """What the canvas shows (RGB; the text over it left out)."""
    from PIL import Image

    url = page.evaluate("() => document.getElementById('view').toDataURL('image/png')")
    png = base64.b64decode(url.split(",", 1)[1])
    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(int)


def stimulated_pixels(rgb: np.ndarray) -> int:
    """Pixels of a stimulated muscle of the near leg (yellow to red, opaque)."""
    r, g, b = rgb[..., 0], rgb[..., 1], rgb[..., 2]
    return int(((r > 190) & (b < 60) & (g < 230)).sum())


def test_the_walker_is_drawn_side_on_and_framed(run, browser):
    with opened(browser, run[0]) as page:
        paused(page)
        rgb = picture(page)
    drawn = np.abs(rgb - BACKGROUND).max(axis=2) > 12
    rows = np.flatnonzero(drawn.any(axis=1))
    assert (rows[-1] - rows[0]) / rgb.shape[0] > 0.75  # the walker fills the view's height
    r, g, b = rgb[..., 0], rgb[..., 1], rgb[..., 2]
    assert ((b > 170) & (r < 90) & (g < 110)).sum() > 2000  # the H3's links (blue)
    assert ((g > 150) & (r < 80) & (b < 90)).sum() > 300  # the reference point (green)
    assert (drawn & (abs(r - 153) < 4) & (abs(g - 153) < 4) & (abs(b - 153) < 4)).sum() > 300
    # (the muscles not stimulated: grey)


def test_the_clock_runs_and_pauses(run, browser):
    with opened(browser, run[0]) as page:
        first = clock(page)
        page.wait_for_timeout(800)
        running = clock(page)
        assert running > first  # it plays when it opens
        paused(page)
        held = clock(page)
        page.wait_for_timeout(500)
        assert clock(page) == held
        page.click("#play")
        assert page.inner_text("#play").endswith("Pause")
        page.wait_for_timeout(500)
        assert clock(page) > held


def test_the_slider_seeks_and_the_page_says_what_happens(run, browser):
    out = run[0]
    _, columns, _ = read_table(out / "ticks.csv")
    time_s = np.array(columns["time"], dtype=float)
    with opened(browser, out) as page:
        assert "high_error (1 of 2)" in page.inner_text("#behaviour")
        paused(page)
        box = page.locator("#slider").bounding_box()
        page.locator("#slider").click(position={"x": 0.75 * box["width"],
                                                "y": box["height"] / 2})
        shown = clock(page)
        assert shown == pytest.approx(0.75 * time_s[-1], abs=3.0)  # where it was clicked
        row = int(np.argmin(np.abs(time_s - shown)))
        assert abs(time_s[row] - shown) < 0.006
        assert page.inner_text("#behaviour") == "behaviour: low_error (2 of 2)"
        cycle = int(float(columns["cycle_right"][row])) + 1
        assert page.inner_text("#cycle") == f"cycle {cycle} of 64 (right leg)"
        assert page.inner_text("#phase") == " · ".join(
            f"{leg} leg {columns[f'phase_{leg}'][row]}" for leg in ("right", "left"))
        for j, joint in enumerate(("right_hip", "right_knee", "left_hip", "left_knee")):
            torque = number(page.inner_text(f"#tau-{j}"), " N·m")
            assert torque == pytest.approx(float(columns[f"exo_torque_{joint}"][row]), abs=0.051)
            err = number(page.inner_text(f"#err-{j}"), "°")  # degrees, as in ticks.csv
            assert err == pytest.approx(float(columns[f"err_{joint}"][row]), abs=0.06)
        channels = [c[3:] for c in columns if c.startswith("pw_")]
        for c, channel in enumerate(channels):
            pw = number(page.inner_text(f"#pw-{c}"), " µs")
            assert pw == pytest.approx(float(columns[f"pw_{channel}"][row]), abs=0.51)
        legend = page.inner_text("#legend")
        for words in ("the walker", "H3 exoskeleton", "reference point",
                      "muscles by stimulation", "left leg"):
            assert words in legend
        assert re.fullmatch(r"[\d.]+ / 70\.\d s", page.inner_text("#position"))


def test_the_muscles_show_over_the_links(run, browser):
    """Hiding the H3's links or the segments (click on their legend line) uncovers no
    muscle: they are drawn over them, and thick enough to see."""
    data = page_data(run[0])
    k = len(data["channels"])
    right = [c for c, name in enumerate(data["channels"]) if name.endswith("_r")]
    pw = values(data["pulse_width"]).reshape(-1, k)[:, right]
    busiest = values(data["time"])[int(np.argmax((pw > 0).sum(axis=1) * 1e3 + pw.sum(axis=1)))]
    with opened(browser, run[0]) as page:
        paused(page)
        seek(page, busiest)
        shown = stimulated_pixels(picture(page))
        assert shown > 400
        for layer in ("exo", "bone"):
            page.click(f'#legend li[data-layer="{layer}"]')
            assert "off" in page.get_attribute(f'#legend li[data-layer="{layer}"]', "class")
            uncovered = stimulated_pixels(picture(page))
            assert abs(uncovered - shown) <= 0.03 * shown, (layer, shown, uncovered)
        page.click('#legend li[data-layer="muscle"]')
        assert stimulated_pixels(picture(page)) < 0.05 * shown  # the muscles were those


def test_the_treadmill_shows_the_belt_and_the_walker_on_it(treadmill, browser):
    data = page_data(treadmill)
    deck = shape(data, "treadmill_deck")
    assert deck["layer"] == "belt" and deck["points"][0] not in data["moving"]
    travel = values(data["belt"])
    assert travel[0] == 0 and travel[-1] < -0.5  # ~1 m/s back, with the loaded foot
    (pelvis,) = shape(data, "pelvis_visual")["points"]
    height = point_track(data, pelvis)[:, 1]
    assert np.ptp(height) > 0.005  # the pelvis rides on its rail
    assert "on the treadmill" in data["subtitle"]
    with opened(browser, treadmill) as page:
        assert "treadmill belt" in page.inner_text("#legend")
        assert "healthy (1 of 1)" in page.inner_text("#behaviour")


def test_a_rig_sessions_ticks_make_a_page_too(run, browser, tmp_path):
    """A rig session's ticks (hapc report: read back from ticks.csv) have no simulated
    physics: the page draws the suspended walker and says it is a session."""
    loaded = load_scenario("high_low_error")
    read = ticks_from_csv(run[0], list(loaded.scenario.channels)).ticks
    session = dataclasses.replace(read, human_torque=None, fes_torque=None, grf=None, body=None,
                                  true_fitness=np.full_like(read.true_fitness, np.nan))
    path, _ = write_animation(tmp_path, session, loaded)
    assert path == tmp_path / ANIMATION_FILE
    data = page_data(tmp_path)
    assert not data["simulated"] and data["total_cycles"] is None and data["belt"] is None
    with opened(browser, tmp_path) as page:
        assert page.inner_text("#behaviour") == "behaviour: the subject's own (rig session)"
        assert re.fullmatch(r"cycle \d+ \(right leg\)", page.inner_text("#cycle"))


def test_no_animation_writes_none(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["simulate", "high_low_error", "--duration", "0.5", "--out", str(out),
                 "--no-animation", "--quiet"]) == 0
    assert (out / "ticks.csv").is_file() and not (out / ANIMATION_FILE).exists()
    assert "animation.html" not in capsys.readouterr().out


@pytest.mark.parametrize("command", [["simulate", "x"], ["compare", "x"], ["sweep", "x"],
                                     ["rig", "x"], ["report", "x"]])
def test_every_command_writing_a_results_folder_takes_no_animation(command):
    parser = build_parser()
    assert parser.parse_args(command).animation is True
    assert parser.parse_args([*command, "--no-animation"]).animation is False


def test_replay_serves_the_animation_until_ctrl_c(run):
    out = run[0]
    process = subprocess.Popen([sys.executable, "-m", "hapc_drake.cli", "replay", str(out),
                                "--port", "0"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               text=True)
    try:
        line = process.stdout.readline()
        url = re.search(r"http://127\.0\.0\.1:\d+/animation\.html", line)
        assert url, (line, process.stderr.read() if process.poll() is not None else "")
        with urllib.request.urlopen(url.group(0), timeout=10) as response:
            assert response.headers["Content-Type"].startswith("text/html")
            assert response.read() == (out / ANIMATION_FILE).read_bytes()
        with pytest.raises(urllib.error.HTTPError) as refused:  # only the animation
            urllib.request.urlopen(url.group(0).replace(ANIMATION_FILE, "ticks.csv"),
                                   timeout=10)
        assert refused.value.code == 404
    finally:
        process.send_signal(signal.SIGINT)
        stdout, _ = process.communicate(timeout=10)
    assert process.returncode == 0 and "stopped serving" in stdout


@pytest.mark.timing  # a rig session, or a run paced to the wall clock
def test_meshcat_shows_the_run_live_at_real_time(tmp_path):
    process = subprocess.Popen([sys.executable, "-m", "hapc_drake.cli", "simulate",
                                "high_low_error", "--duration", "1.5", "--meshcat",
                                "--no-animation", "--quiet", "--out", str(tmp_path / "run")],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    lines = [process.stdout.readline(), process.stdout.readline()]
    url = re.search(r"live view: (http://localhost:\d+)", "".join(lines))
    assert url, (lines, process.communicate()[1])
    with urllib.request.urlopen(url.group(1), timeout=10) as response:  # Meshcat's viewer
        assert "MeshCat" in response.read().decode("utf-8", "replace")
    stdout, stderr = process.communicate(timeout=60)
    assert process.returncode == 0, stderr  # the live overlay drew every frame
    wall = re.search(r"simulated 1\.5 s in ([\d.]+) s wall .*build ([\d.]+) s", stdout)
    assert wall, stdout  # paced to the wall clock from the start (the build counts)
    assert float(wall.group(1)) + float(wall.group(2)) >= 1.4, stdout


def test_replay_says_what_is_missing(tmp_path, capsys):
    assert main(["replay", str(tmp_path / "nowhere")]) == 2
    assert "not a folder" in capsys.readouterr().err
    assert main(["replay", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert f"has no {ANIMATION_FILE}" in err and "--no-animation" in err


def test_frames_are_ticks_at_25_hz_and_at_most_7500():
    assert frame_step(100.0, 7024) == 4  # 70 s: 25 frames per second
    assert frame_step(100.0, 60_000) == 8  # 10 minutes: 7500 frames, 12.5 per second
    assert frame_step(1000.0, 10) == 40 and frame_step(10.0, 10) == 1


def test_the_belt_moves_with_the_loaded_foot():
    time_s = np.arange(6) * 0.1
    right = -1.0 * time_s  # on the belt, going back at 1 m/s
    left = 0.5 * time_s  # in the air, swinging forward
    load = np.array([[600.0, 0.0]] * 4 + [[0.0, 0.0]] * 2)  # then neither foot is loaded
    travel = belt_travel(time_s, np.column_stack([right, left]), load)
    np.testing.assert_allclose(travel, [0.0, -0.1, -0.2, -0.3, -0.4, -0.5])  # on at 1 m/s
    both = np.array([[300.0, 300.0]] * 6)  # shared load: the mean of the two
    np.testing.assert_allclose(belt_travel(time_s, np.column_stack([right, -right]), both), 0.0,
                               atol=1e-12)
