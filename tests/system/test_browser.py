"""The HTML report in a real browser: Debian's ``chromium-headless-shell`` (``make
system-deps`` installs it), driven by playwright. Offline, the page loads within 2 s, asks
for nothing but its own file, logs no error, draws every figure at a readable size, prints
to a PDF of several pages, and is photographed at 1280 × 800."""

from __future__ import annotations

import os
import re
import shutil
import time
from pathlib import Path

import pytest
from test_report import CAMPAIGN

from dfid import cli

from conftest import STRICT

#: The browsers tried, in order (``chromium`` is Debian's full one).
BROWSERS = ("chromium-headless-shell", "chromium")
#: A folder to keep the screenshot in (``DFID_SCREENSHOTS``), to look at.
SHOTS = os.environ.get("DFID_SCREENSHOTS")


def _browser() -> str:
    found = next((shutil.which(b) for b in BROWSERS if shutil.which(b)), None)
    if found is None:
        why = "no Chromium on PATH: make system-deps installs chromium-headless-shell"
        if STRICT:  # in CI the set-up installs it: missing, the test fails
            pytest.fail(why)
        pytest.skip(why)
    return found


@pytest.fixture(scope="module")
def report(tmp_path_factory) -> Path:
    pytest.importorskip("matplotlib")
    folder = tmp_path_factory.mktemp("browser")
    (folder / "camp.toml").write_text(CAMPAIGN)
    assert cli.main(["replicate", str(folder / "camp.toml"), "-q"]) == 0
    out = folder / "html"
    assert cli.main(["report", str(folder / "camp-session"), "--html", "--out", str(out)]) == 0
    return out / "report.html"


def test_the_html_report_in_a_real_browser(report, tmp_path):
    executable = _browser()
    sync_api = pytest.importorskip("playwright.sync_api")
    image = pytest.importorskip("PIL.Image")
    url = report.resolve().as_uri()
    with sync_api.sync_playwright() as p:
        browser = p.chromium.launch(executable_path=executable, args=["--no-sandbox"])
        try:
            context = browser.new_context(offline=True, viewport={"width": 1280, "height": 800})
            page = context.new_page()
            requests: list[str] = []
            errors: list[str] = []
            page.on("request", lambda r: requests.append(r.url))
            page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
            page.on("pageerror", lambda e: errors.append(str(e)))
            started = time.perf_counter()
            page.goto(url, wait_until="load")
            loaded = time.perf_counter() - started
            assert loaded < 2.0, f"{loaded:.2f} s to load"
            assert [u for u in requests if not u.startswith("data:")] == [url]
            assert errors == []
            figures = page.locator("figure")
            assert figures.count() >= 5
            for i in range(figures.count()):
                figure = figures.nth(i)
                assert figure.locator("svg, img").count() == 1, figure.get_attribute("id")
                box = figure.bounding_box()
                assert box is not None and box["width"] > 400 and box["height"] > 150, box
            shot = tmp_path / "report.png"
            page.screenshot(path=str(shot))
            if SHOTS:  # to look at, as an engineer would
                page.screenshot(path=str(Path(SHOTS) / "report-1280x800.png"))
            pdf = page.pdf(format="A4")
        finally:
            browser.close()
    with image.open(shot) as png:
        assert png.size == (1280, 800)
        lightest, darkest = png.convert("L").getextrema()[::-1]
        assert lightest - darkest > 100  # text on a page, not a blank frame
    pages = len(re.findall(rb"/Type\s*/Page(?!s)", pdf))
    assert pdf.startswith(b"%PDF") and pages > 1, pages
