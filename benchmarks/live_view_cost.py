"""What the operator's live view costs the rig loop: `hapc rig rig_emulated` twice for the same
duration, once with `--no-view` and once with the view watched by headless Chromium (the
browser on the same machine, as at a rig with one PC), and the tick latency and lateness of
each from its summary.json; plus how often the page's clock changed (the view's update rate,
sampled in the browser). Needs Chromium and playwright (`pip install '.[test]'`).

    python benchmarks/live_view_cost.py [SECONDS] [--out DIR]     (default 120 s, a temp folder)
"""

from __future__ import annotations

import argparse
import json
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from hapc_drake.rig.view.page import TEXT_CHANGES_JS

URL = re.compile(r"http://127\.0\.0\.1:\d+/\?token=\S+")
SAMPLE_S = 10.0  # the update rate is counted over this long, in the browser
START_TIMEOUT_S = 120.0
CLOCK_CLASS = "hapc-clock"


def session(seconds: float, out: Path, view: bool) -> tuple[dict, float | None]:
    """Run one emulated session into `out`; its summary's rig block and, with the view, the
    page's updates per second."""
    command = [sys.executable, "-m", "hapc_drake.cli", "rig", "rig_emulated", "--duration",
               f"{seconds:g}", "--out", str(out)] + ([] if view else ["--no-view"])
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
                               text=True)
    rate = None
    if view:
        from playwright.sync_api import sync_playwright

        deadline = time.monotonic() + START_TIMEOUT_S
        url = None
        while url is None and time.monotonic() < deadline:
            line = process.stdout.readline()
            if not line:
                break
            url = URL.search(line)
        if url is None:
            process.kill()
            raise SystemExit("the session printed no live-view URL")
        chromium = shutil.which("chromium") or shutil.which("chromium-browser")
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=chromium, args=["--no-sandbox"])
            page = browser.new_page()
            page.goto(url.group(0))
            rate = page.evaluate(TEXT_CHANGES_JS, [CLOCK_CLASS, SAMPLE_S * 1e3]) / SAMPLE_S
            process.wait()  # watched to the end
            browser.close()
    else:
        process.wait()
    process.stdout.close()
    return json.loads((out / "summary.json").read_text())["rig"], rate


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("seconds", nargs="?", type=float, default=120.0)
    parser.add_argument("--out", type=Path, default=None, help="keep the two sessions here")
    args = parser.parse_args()
    root = args.out or Path(tempfile.mkdtemp(prefix="hapc-view-cost-"))
    print("view      ran (s)  late  latency p50 / p99 / max (ms)  lateness p99 (ms)  updates/s")
    for view in (False, True):
        rig, rate = session(args.seconds, root / ("view" if view else "no-view"), view)
        t = rig["timing"]
        print(f"{'watched' if view else 'off':8} {t['ticks'] / t['rate_hz']:8.1f} "
              f"{t['late_ticks']:5d}  {t['latency_p50_ms']:.2f} / {t['latency_p99_ms']:.2f} / "
              f"{t['latency_max_ms']:.1f}{'':14}{t['late_p99_ms']:.2f}"
              f"{'':14}{'—' if rate is None else f'{rate:.1f}'}   ({rig['outcome']})")
    print(f"sessions: {root}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
