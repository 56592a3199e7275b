"""``dfid report SESSION --html``: the report as one page that loads nothing from anywhere."""

from __future__ import annotations

from html.parser import HTMLParser
from pathlib import Path

import pytest

from dfid import cli, page

CAMPAIGN = """
[rig]
bench = "linear"
[target]
lap = true
[model]
taps = 200
seconds = 8.0
[run]
iterations = 3
"""


class _Page(HTMLParser):
    """Every tag with its attributes, and the text of the headings."""

    def __init__(self) -> None:
        super().__init__()
        self.tags: list[tuple[str, dict]] = []
        self.headings: list[str] = []
        self._in: str | None = None

    def handle_starttag(self, tag, attrs):
        self.tags.append((tag, dict(attrs)))
        if tag in ("h1", "h2", "h3"):
            self._in = tag
            self.headings.append("")

    def handle_endtag(self, tag):
        if tag == self._in:
            self._in = None

    def handle_data(self, data):
        if self._in:
            self.headings[-1] += data


@pytest.fixture(scope="module")
def session(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("report")
    path = folder / "camp.toml"
    path.write_text(CAMPAIGN)
    assert cli.main(["replicate", str(path), "-q"]) == 0
    return folder / "camp-session"


def test_the_html_report_is_one_page_with_every_figure_inline(session, tmp_path, capsys):
    pytest.importorskip("matplotlib")
    assert cli.main(["report", str(session), "--out", str(tmp_path / "md")]) == 0
    pngs = sorted(p.stem for p in (tmp_path / "md").glob("*.png"))
    assert cli.main(["report", str(session), "--html", "--out", str(tmp_path)]) == 0
    assert "one file, figures inside" in capsys.readouterr().out
    assert sorted(p.name for p in tmp_path.iterdir() if p.is_file()) == ["report.html"]
    text = (tmp_path / "report.html").read_text()
    parsed = _Page()
    parsed.feed(text)
    # Nothing to fetch: no script, stylesheet, frame or remote image; images are data URIs.
    for tag, attrs in parsed.tags:
        assert tag not in ("script", "link", "iframe", "object", "embed"), tag
        for key in ("src", "href"):
            value = attrs.get(key)
            if value is not None:
                assert value.startswith(("data:image/png;base64,", "#")), (tag, key, value[:40])
    assert "http://" not in text.replace("http://www.w3.org/", "")  # SVG's own namespaces
    assert "https://" not in text
    # Every figure of the PNG report is on the page, as SVG or a PNG.
    figures = [a["id"] for t, a in parsed.tags if t == "figure"]
    assert sorted(figures) == pngs and len(pngs) >= 5
    assert "@media print" in text
    assert parsed.headings[0].startswith("dfid session")
    assert {"Runs", "Figures"} <= set(parsed.headings)
    assert any(t == "table" for t, _ in parsed.tags)


def test_a_damaged_sweep_is_one_line_in_either_form(tmp_path, capsys):
    (tmp_path / "sweep.json").write_text("{}")
    for form in ([], ["--html"]):
        assert cli.main(["report", str(tmp_path), *form]) == 2
        err = capsys.readouterr().err
        assert err.startswith("dfid: error:") and "Traceback" not in err


def test_the_markdown_subset_renders_and_escapes():
    html = page.render(
        "t <x>",
        [
            "# Title with `code` and **bold**",
            "",
            "A paragraph",
            "on two lines <b>not bold</b>.",
            "",
            "- one",
            "- two",
            "",
            "| a | b |",
            "|---|---|",
            "| 1 | `x` |",
            "",
            "![missing](missing.png)",
        ],
        {},
    )
    assert "<title>t &lt;x&gt;</title>" in html
    assert "<h1>Title with <code>code</code> and <strong>bold</strong></h1>" in html
    assert "<p>A paragraph on two lines &lt;b&gt;not bold&lt;/b&gt;.</p>" in html
    assert "<ul><li>one</li><li>two</li></ul>" in html
    assert (
        "<thead><tr><th>a</th><th>b</th></tr></thead>" in html
        and '<td class="num">1</td>' in html
        and "<td><code>x</code></td>" in html
    )
    assert "missing" not in html.split("</table>")[1]  # a figure it was not given: left out


def test_a_figure_over_the_svg_limit_is_embedded_as_png(monkeypatch):
    plt = pytest.importorskip("matplotlib.pyplot")
    fig, ax = plt.subplots()
    ax.plot([0, 1, 0])
    small = page.render("f", ["![f](f.png)"], {"f": fig})
    assert '<figure id="f"><svg' in small and "data:image/png" not in small
    monkeypatch.setattr(page, "SVG_LIMIT", 1000)
    html = page.render("f", ["![f](f.png)"], {"f": fig})
    assert '<figure id="f"><img alt="f" src="data:image/png;base64,' in html
    assert "<svg" not in html
    plt.close(fig)


def test_the_report_shows_the_campaign_as_toml_and_no_run_nobody_reached(session, tmp_path):
    assert cli.main(["report", str(session), "--out", str(tmp_path)]) == 0
    text = (tmp_path / "summary.md").read_text()
    assert "| [target] | lap | `true` |" in text and "`True`" not in text
    assert "| method | run 1 | run 2 | last | runs |" in text  # 3 runs: no run 3, 5 or 10
    assert "Status: **finished**: used the budget" in text


def test_every_run_has_its_acceptance_metrics_in_the_runs_table(session, tmp_path):
    import json

    assert cli.main(["report", str(session), "--out", str(tmp_path)]) == 0
    text = (tmp_path / "summary.md").read_text()
    table = text.split("## Runs\n\n")[1].split("\n\n")[0].splitlines()
    head = [c.strip() for c in table[0].strip("|").split("|")]
    assert head[:3] == ["run", "accepted", "clipped"] and "TRAC (worst)" in head
    runs = json.loads((session / "manifest.json").read_text())["runs"]
    assert len(table) == 2 + len(runs)
    assert ("global RMS (dB)" in head) == any(
        "global_rms_db" in r.get("acceptance", {}) for r in runs
    )
    assert "global RMS (dB)" in head  # a bench session scores them
    for line, run in zip(table[2:], runs, strict=True):
        row = dict(zip(head, (c.strip() for c in line.strip("|").split("|")), strict=True))
        worst = min(float(v) for v in run["metrics"]["trac"])
        assert float(row["TRAC (worst)"]) == pytest.approx(worst, abs=5e-3, nan_ok=True)
        for key, label in (
            ("global_rms_db", "global RMS (dB)"),
            ("global_asd_db", "global ASD (dB)"),
        ):
            if key in run.get("acceptance", {}):
                want = float(run["acceptance"][key])  # none for the zero drive's run 0
                got = float(row[label]) if row[label] else float("nan")
                assert got == pytest.approx(want, abs=5e-3, nan_ok=True)
