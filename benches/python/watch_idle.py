"""What ``dfid watch`` costs while nothing happens: its CPU share and resident memory with a
real browser (headless Chromium) polling the page, over a finished session, medians of
repeated windows. The issue's goal: under 2 % of a core and at most 50 MB.

    python benches/python/watch_idle.py [--seconds 10] [--windows 3]
"""

from __future__ import annotations

import argparse
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import psutil
from playwright.sync_api import sync_playwright

from dfid import cli

CAMPAIGN = """
[rig]
bench = "linear"
[target]
lap = true
[model]
taps = 200
seconds = 8.0
[run]
iterations = 5
"""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=10.0, help="each window (s)")
    parser.add_argument("--windows", type=int, default=3)
    args = parser.parse_args()
    browser_path = shutil.which("chromium-headless-shell") or shutil.which("chromium")
    if browser_path is None:
        sys.exit("no Chromium on PATH: make system-deps installs chromium-headless-shell")
    with tempfile.TemporaryDirectory() as tmp:
        (Path(tmp) / "c.toml").write_text(CAMPAIGN)
        assert cli.main(["replicate", str(Path(tmp) / "c.toml"), "-q"]) == 0
        server = subprocess.Popen(
            [sys.executable, "-m", "dfid", "watch", str(Path(tmp) / "c-session"), "--port", "0"],
            stdout=subprocess.PIPE,
            text=True,
        )
        try:
            assert server.stdout is not None
            url = next(w for w in server.stdout.readline().split() if w.startswith("http://"))
            proc = psutil.Process(server.pid)
            with sync_playwright() as p:
                browser = p.chromium.launch(executable_path=browser_path, args=["--no-sandbox"])
                page = browser.new_page()
                page.goto(url)
                page.wait_for_selector("tr.run")
                shares, rss = [], []
                for _ in range(args.windows):
                    before, t0 = sum(proc.cpu_times()[:2]), time.perf_counter()
                    page.wait_for_timeout(args.seconds * 1000)
                    used = sum(proc.cpu_times()[:2]) - before
                    shares.append(100 * used / (time.perf_counter() - t0))
                    rss.append(proc.memory_info().rss / 2**20)
                browser.close()
        finally:
            server.terminate()
            server.wait()
    print(
        f"dfid watch, a browser polling every second, {args.windows} windows of {args.seconds:g} s"
    )
    print("| CPU, % of a core (median / max) | resident MB (median / max) |")
    print("|---|---|")
    print(
        f"| {statistics.median(shares):.2f} / {max(shares):.2f} "
        f"| {statistics.median(rss):.1f} / {max(rss):.1f} |"
    )


if __name__ == "__main__":
    main()
