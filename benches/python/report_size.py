"""The HTML report of a durability-size session: a 7-post car (7 drives x 12 responses), a
20-minute road load, 10 runs. Its size, and how long headless Chromium takes to open it
offline, with the requests it makes (issue 30's goals: at most 5 MB, 2 s, none).

    python benches/python/report_size.py [--minutes 20] [--runs 10] [--loads 3]
"""

from __future__ import annotations

import argparse
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

from playwright.sync_api import sync_playwright

from dfid import cli, io, seven_post

CAMPAIGN = """
[rig]
bench = "seven_post"
[target]
file = "road.npz"
[method]
name = "newton"
[run]
iterations = {iterations}
"""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=float, default=20.0)
    parser.add_argument("--runs", type=int, default=10)
    parser.add_argument("--loads", type=int, default=3, help="times the page is opened")
    args = parser.parse_args()
    browser_path = shutil.which("chromium-headless-shell") or shutil.which("chromium")
    if browser_path is None:
        sys.exit("no Chromium on PATH: make system-deps installs chromium-headless-shell")
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        rig = seven_post.seven_post()
        road = seven_post.road_load(60 * args.minutes, 11, fs=rig.fs)
        io.write(
            folder / "road.npz",
            io.TimeHistory(rig.run(road), rig.fs, rig.output_names, rig.output_units),
        )
        (folder / "c.toml").write_text(CAMPAIGN.format(iterations=args.runs + 1))
        t0 = time.perf_counter()
        assert cli.main(["replicate", str(folder / "c.toml"), "-q"]) == 0
        campaign_s = time.perf_counter() - t0
        t0 = time.perf_counter()
        out = folder / "html"
        assert cli.main(["report", str(folder / "c-session"), "--html", "--out", str(out)]) == 0
        report_s = time.perf_counter() - t0
        page_path = out / "report.html"
        size = page_path.stat().st_size / 1e6
        url = page_path.resolve().as_uri()
        loads, requests = [], []
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=browser_path, args=["--no-sandbox"])
            for _ in range(args.loads):
                context = browser.new_context(offline=True, viewport={"width": 1280, "height": 800})
                page = context.new_page()
                seen: list[str] = []
                page.on("request", lambda r, seen=seen: seen.append(r.url))
                started = time.perf_counter()
                page.goto(url, wait_until="load")
                loads.append(time.perf_counter() - started)
                requests.append(len([u for u in seen if u != url and not u.startswith("data:")]))
                context.close()
            browser.close()
    print(
        f"7-post, {args.minutes:g} min road load, {args.runs} runs: campaign {campaign_s:.0f} s, "
        f"report {report_s:.1f} s"
    )
    print("| report.html (MB) | load in headless Chromium, s (median / max) | requests |")
    print("|---|---|---|")
    print(f"| {size:.2f} | {statistics.median(loads):.2f} / {max(loads):.2f} | {max(requests)} |")


if __name__ == "__main__":
    main()
