"""How long a results folder's animation.html takes to open in headless Chromium (the system's,
driven by playwright; every host but this one unresolvable, as offline): from the start of
navigation to the page's first frame drawn, with every script run and every data: fetch
answered (a Meshcat page's commands). A fresh browser per run; prints each run, the median,
the page's size and the machine. With no file given, writes one first (`hapc simulate
high_low_error`, the 64 cycles). `--software-webgl` gives the browser SwiftShader's WebGL (what
a Meshcat page needs headless; a canvas page then draws through it too).

    python benchmarks/animation_open.py [FILE.html] [--runs N] [--software-webgl] [--timeout S]
"""

from __future__ import annotations

import argparse
import os
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

# Counts the page's fetches and body reads still unanswered (Meshcat's static page: one of
# each per command); each is counted done only after the page's own handlers of it have run.
PENDING_FETCHES_JS = """
window.__pending = 0;
const counted = (promise) => {
  window.__pending += 1;
  const done = () => setTimeout(() => { window.__pending -= 1; }, 0);
  promise.then(done, done);
  return promise;
};
const __fetch = window.fetch;
window.fetch = (...args) => counted(__fetch(...args));
const __arrayBuffer = Response.prototype.arrayBuffer;
Response.prototype.arrayBuffer = function () { return counted(__arrayBuffer.call(this)); };
"""
# Resolves after the next two animation frames: the page has drawn since.
DRAWN_JS = "() => new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))"
READY_JS = "() => window.__pending === 0 && (window.hapcReady === undefined || window.hapcReady)"


def chromium() -> str:
    """The system's Chromium."""
    found = next((p for p in map(shutil.which, ("chromium", "chromium-browser",
                                                "google-chrome")) if p), None)
    if found is None:
        raise SystemExit("no Chromium found (Debian: apt-get install chromium)")
    return found


def open_once(file: Path, timeout_s: float, software_webgl: bool) -> float:
    """Seconds from navigation to the page's first frame drawn with its data loaded."""
    from playwright.sync_api import sync_playwright

    flags = ["--no-sandbox", "--host-resolver-rules=MAP * ~NOTFOUND"]
    if software_webgl:
        flags += ["--use-angle=swiftshader", "--enable-unsafe-swiftshader"]
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=chromium(), args=flags)
        page = browser.new_page(viewport={"width": 1280, "height": 720})
        page.add_init_script(PENDING_FETCHES_JS)
        page.set_default_timeout(timeout_s * 1e3)
        started = time.perf_counter()
        page.goto(file.resolve().as_uri(), wait_until="load")
        page.wait_for_function(READY_JS, polling=50)
        page.evaluate(DRAWN_JS)
        elapsed = time.perf_counter() - started
        browser.close()
    return elapsed


def machine() -> str:
    """This machine in a line: CPUs, processor, OS, Chromium's version."""
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    version = subprocess.run([chromium(), "--version"], capture_output=True, text=True,
                             timeout=60).stdout.strip()
    return f"{os.cpu_count()} cores, {cpu}, {platform.platform()}, {version}"


def written_page(folder: Path) -> Path:
    """The 64-cycle run's animation.html, written into `folder`."""
    subprocess.run([sys.executable, "-m", "hapc_drake.cli", "simulate", "high_low_error",
                    "--out", str(folder / "run"), "--quiet"], check=True,
                   stdout=subprocess.DEVNULL)
    return folder / "run" / "animation.html"


def main() -> int:
    """Open the page `--runs` times; print each, the median and the machine."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("file", nargs="?", type=Path, help="an animation.html (default: "
                        "write high_low_error's)")
    parser.add_argument("--runs", type=int, default=5)
    parser.add_argument("--software-webgl", action="store_true",
                        help="SwiftShader's WebGL (a Meshcat page's 3-D needs it headless)")
    parser.add_argument("--timeout", type=float, default=600.0, help="per run, s")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        file = args.file or written_page(Path(tmp))
        print(f"{file}: {file.stat().st_size / 1e6:.2f} MB")
        times = []
        for n in range(args.runs):
            times.append(open_once(file, args.timeout, args.software_webgl))
            print(f"  run {n + 1}: opened in {times[-1]:.2f} s", flush=True)
    webgl = ", software WebGL" if args.software_webgl else ""
    print(f"median {statistics.median(times):.2f} s of {args.runs} runs{webgl}; machine: "
          f"{machine()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
