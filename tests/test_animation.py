"""Every run in the browser: `hapc simulate` writes animation.html, a self-contained Meshcat
recording (no remote script) whose frames are the run's ticks — the reference markers where
the reference posture puts the knee and ankle (derived by hand from ticks.csv), the muscles'
colours their excitation — and that headless Chromium renders, offline, unlike an empty
scene, with its playback controls; no Meshcat server is left running, with no display;
--no-animation writes none; `hapc replay DIR` serves it; every command that writes a results
folder takes --no-animation."""

import base64
import contextlib
import io
import os
import re
import signal
import subprocess
import sys
import urllib.error
import urllib.request
from pathlib import Path

import msgpack
import numpy as np
import pytest
from conftest import CHROMIUM, needs_chromium
from pydrake.common.yaml import yaml_load

from hapc_drake.animation import ANIMATION_FILE
from hapc_drake.animation.overlay import CAMERA_M, TARGET_M, quiet_meshcat
from hapc_drake.animation.scene import SATURATION_RGB, THRESHOLD_RGB
from hapc_drake.cli.main import build_parser, main
from hapc_drake.results.ticks_csv import read_table

SECONDS = 3.0  # of high_low_error: 300 ticks at 100 Hz, 75 frames at 25 Hz
TICKS_PER_FRAME = 4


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


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """A 3 s `hapc simulate high_low_error` with no display; its folder, output and the ports
    this process listened on before and after."""
    out = tmp_path_factory.mktemp("animation") / "run"
    display = os.environ.pop("DISPLAY", None)
    before = listening_ports()
    try:
        printed = io.StringIO()
        with contextlib.redirect_stdout(printed):
            assert main(["simulate", "high_low_error", "--duration", str(SECONDS), "--out",
                         str(out), "--quiet"]) == 0
    finally:
        if display is not None:
            os.environ["DISPLAY"] = display
    return out, printed.getvalue(), before, listening_ports()


def commands(html: str) -> list[dict]:
    """The Meshcat commands the file holds (msgpack, base64 in data: URLs)."""
    blobs = re.findall(r'fetch\("data:application/octet-binary;base64,([^"]+)"\)', html)
    return [msgpack.unpackb(base64.b64decode(b)) for b in blobs]


def tracks(html: str) -> dict[tuple[str, str], list[dict]]:
    """The recording's keyframes by (path, property track)."""
    (animation,) = [c for c in commands(html) if c.get("type") == "set_animation"]
    return {(a["path"], t["name"]): t["keys"] for a in animation["animations"]
            for t in a["clip"]["tracks"]}


def test_the_file_is_written_in_time_with_no_server_left(run):
    out, printed, before, after = run
    file = out / ANIMATION_FILE
    assert file.is_file()
    assert after == before  # the private Meshcat server is gone
    said = re.search(r"wrote results in ([\d.]+) s, animation.html in ([\d.]+) s "
                     r"\(([\d.]+) MB\)", printed)
    assert said, printed
    assert float(said.group(2)) <= float(said.group(1))  # at most doubles the writing
    assert float(said.group(3)) == pytest.approx(file.stat().st_size / 1e6, abs=0.06)
    assert "animation.html" in printed.split("results:")[1]  # listed with the folder's files


def test_the_file_is_self_contained(run):
    html = (run[0] / ANIMATION_FILE).read_text(encoding="utf-8")
    assert not re.search(r"<script[^>]*\bsrc\s*=", html, re.IGNORECASE)  # scripts inlined
    assert not re.search(r"<link\b", html, re.IGNORECASE)  # no stylesheet to fetch
    assert not re.search(r"fetch\(\s*[\"']https?:", html)  # data: URLs only
    assert len(html) < 8e6  # 3 s of run


def test_the_recording_is_the_run(run):
    """Markers at the knee and ankle of the reference posture, by hand from ticks.csv's q_ref
    and the model's segment lengths; the muscles coloured by their excitation."""
    out = run[0]
    html = (out / ANIMATION_FILE).read_text(encoding="utf-8")
    keys = tracks(html)
    _, columns, rows = read_table(out / "ticks.csv")
    assert rows == round(SECONDS * 100)
    frames = np.arange(0, rows, TICKS_PER_FRAME)
    # The plant's visual geometry: every body of the leg and the H3, with a pose per frame.
    drawn = {c["path"].split("/")[4] for c in commands(html) if c.get("type") == "set_object"
             and c["path"].startswith("/drake/walker/")}
    bodies = {f"{b}_{s}" for b in ("femur", "tibia", "foot", "exo_thigh", "exo_shank")
              for s in "rl"}
    assert {"pelvis", *bodies} <= drawn
    for body in bodies:
        assert len(keys[(f"/drake/walker/leg_h3/{body}", ".position")]) == len(frames)
    # Reference markers: pelvis 1 m up; OpenSim's frame (x forward, y up, z right) in the
    # world is (x, −z, y); hip centre, knee offset in the femur and ankle in the tibia
    # scaled by height / 1.80 m; the hip turns the femur by q_hip, the knee the tibia back.
    subject = yaml_load(filename=str(out / "subject.yaml"))
    s = subject["height_m"] / 1.80
    for leg, side in (("right", 1.0), ("left", -1.0)):
        hip = np.deg2rad(np.array(columns[f"q_ref_{leg}_hip"], dtype=float)[frames])
        knee = np.deg2rad(np.array(columns[f"q_ref_{leg}_knee"], dtype=float)[frames])
        centre = np.array([-0.0707, -0.0661]) * s
        knee_x = centre[0] - 0.0045 * s * np.cos(hip) + 0.39582 * s * np.sin(hip)
        knee_y = centre[1] - 0.0045 * s * np.sin(hip) - 0.39582 * s * np.cos(hip)
        shank = hip - knee
        ankle_x, ankle_y = knee_x + 0.43 * s * np.sin(shank), knee_y - 0.43 * s * np.cos(shank)
        for joint, x, y in (("knee", knee_x, knee_y), ("ankle", ankle_x, ankle_y)):
            track = keys[(f"/hapc/reference/{leg}_{joint}", ".position")]
            assert [k["time"] for k in track] == list(range(len(frames)))
            expected = np.column_stack([x, np.full_like(x, -side * 0.0835 * s), 1.0 + y])
            np.testing.assert_allclose([k["value"] for k in track], expected, atol=2e-5)
    # Colours: grey when off, yellow at threshold → red at saturation, by the excitation.
    stimulated = 0
    for channel, muscle in subject["muscles"].items():
        if f"pw_{channel}" not in columns:
            continue
        pw = np.array(columns[f"pw_{channel}"], dtype=float)[frames]
        (track,) = [v for (path, name), v in keys.items() if name == ".material.color"
                    and path.endswith(f"/{channel}_0/<object>")]
        for k in track:
            p = pw[k["time"]]
            e = min(max((p - muscle["u_thr_us"]) / (muscle["u_sat_us"] - muscle["u_thr_us"]),
                        0.0), 1.0)
            rgb = THRESHOLD_RGB + e * (SATURATION_RGB - THRESHOLD_RGB) if p > 0 else [0.6] * 3
            np.testing.assert_allclose(k["value"], rgb, atol=1e-5)  # pw: 6 digits
            stimulated += p > 0
        changes = np.flatnonzero(np.diff(pw) != 0)
        assert {int(c) for c in changes} <= {k["time"] for k in track}  # every change kept
    assert stimulated > 10


def screenshot(chromium: str, html: Path, png: Path, profile: Path) -> np.ndarray:
    """Headless Chromium's picture (RGB) of `html` after 2.5 s of virtual time, software
    WebGL, every host but this one unresolvable (the file must render offline)."""
    subprocess.run([chromium, "--headless", "--no-sandbox", "--use-angle=swiftshader",
                    "--enable-unsafe-swiftshader", "--hide-scrollbars",
                    "--host-resolver-rules=MAP * ~NOTFOUND", f"--user-data-dir={profile}",
                    "--window-size=800,600", "--virtual-time-budget=2500",
                    f"--screenshot={png}", html.resolve().as_uri()],
                   check=True, capture_output=True, timeout=120)
    from PIL import Image

    return np.asarray(Image.open(png).convert("RGB")).astype(int)


def quiet_meshcat_html() -> str:
    """An empty scene's HTML, seen by the animation's camera."""
    from pydrake.geometry import MeshcatParams

    meshcat = quiet_meshcat(MeshcatParams(host="localhost", port=0, show_stats_plot=False))
    meshcat.SetCameraPose(np.array(CAMERA_M), np.array(TARGET_M))
    return meshcat.StaticHtml()


@needs_chromium
def test_headless_chromium_renders_the_walker(run, tmp_path):
    empty = quiet_meshcat_html()
    (tmp_path / "empty.html").write_text(empty, encoding="utf-8")
    walker = screenshot(CHROMIUM, run[0] / ANIMATION_FILE, tmp_path / "walker.png",
                        tmp_path / "profile")
    scene = screenshot(CHROMIUM, tmp_path / "empty.html", tmp_path / "empty.png",
                       tmp_path / "profile")
    differ = np.abs(walker - scene).max(axis=2) > 30
    assert differ.mean() > 0.008, differ.mean()  # the walker: ~1.5 % of the picture

    def blue(picture):  # the H3's links (the axes' z line is blue too: in both pictures)
        r, g, b = picture[..., 0], picture[..., 1], picture[..., 2]
        return ((b > 150) & (r < 90) & (g < 110)).sum()

    def green(picture):  # the reference markers (the axes' y line is a paler green)
        r, g, b = picture[..., 0], picture[..., 1], picture[..., 2]
        return ((g > 120) & (r < 100) & (b < 100)).sum()

    assert blue(walker) > blue(scene) + 600
    assert green(walker) > green(scene) + 30
    dom = subprocess.run([CHROMIUM, "--headless", "--no-sandbox", "--use-angle=swiftshader",
                          "--enable-unsafe-swiftshader", "--host-resolver-rules=MAP * ~NOTFOUND",
                          f"--user-data-dir={tmp_path / 'profile'}", "--virtual-time-budget=2000",
                          "--dump-dom", (run[0] / ANIMATION_FILE).resolve().as_uri()],
                         check=True, capture_output=True, text=True, timeout=120).stdout
    controls = set(re.findall(r'class="property-name">([^<]*)<', dom))
    assert {"play", "pause", "reset", "time", "timeScale"} <= controls  # playback controls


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
    from hapc_drake.animation.recording import frame_step, keyframes

    assert frame_step(100.0, 7024) == 4  # 70 s: 25 frames per second
    assert frame_step(100.0, 60_000) == 8  # 10 minutes: 7500 frames, 12.5 per second
    assert frame_step(1000.0, 10) == 40 and frame_step(10.0, 10) == 1
    grey, red = [0.6, 0.6, 0.6], [0.85, 0.0, 0.0]
    colours = np.array([[grey], [grey], [grey], [red], [red], [grey]])
    assert keyframes(colours)[:, 0].tolist() == [True, False, True, True, True, True]
