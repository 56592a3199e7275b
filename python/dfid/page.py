"""A report as one self-contained HTML page: the markdown that :mod:`dfid.campaign.report` writes
(headings, paragraphs, lists, tables, ``**bold**`` and ``code``) with its figures inline, as
SVG, or as a PNG data URI where the SVG would be large (a long time history). It loads
nothing from anywhere and runs no script; it prints to a sensible PDF."""

from __future__ import annotations

import base64
import html
import io
import re
from collections.abc import Mapping, Sequence

__all__ = ["SVG_LIMIT", "render"]

SVG_LIMIT = 1_500_000
"""Bytes of SVG above which a figure is embedded as a PNG instead."""

_STYLE = """
body { font: 15px/1.45 system-ui, -apple-system, "Segoe UI", sans-serif; color: #1b1f24;
       max-width: 1180px; margin: 2em auto; padding: 0 1.5em; }
h1 { font-size: 1.6em; border-bottom: 2px solid #d0d7de; padding-bottom: .3em; }
h2 { font-size: 1.25em; margin-top: 2em; border-bottom: 1px solid #d0d7de; }
h3 { font-size: 1.05em; }
code { font: .9em ui-monospace, SFMono-Regular, Menlo, monospace; background: #f3f4f6;
       padding: .1em .3em; border-radius: 3px; }
table { border-collapse: collapse; margin: 1em 0; font-variant-numeric: tabular-nums; }
th, td { border: 1px solid #d0d7de; padding: .25em .6em; text-align: left; }
td.num { text-align: right; }
thead th { background: #f6f8fa; }
.wide { overflow-x: auto; }
figure { margin: 1.5em 0; }
figure svg, figure img { max-width: 100%; height: auto; }
figcaption { color: #57606a; font-size: .9em; }
@media print {
  body { max-width: none; margin: 0; font-size: 10pt; }
  h2 { break-after: avoid; }
  table, figure { break-inside: avoid; }
  .wide { overflow: visible; }
}
"""


def render(title: str, lines: Sequence[str], figures: Mapping[str, object]) -> str:
    """The page: ``lines`` of markdown, and ``figures`` (matplotlib figures by name) where
    the markdown shows ``![name](...)``.

    Parameters
    ----------
    title : str
    lines : sequence of str
    figures : mapping of str to matplotlib.figure.Figure
    """
    body = "\n".join(_blocks(list(lines), figures))
    return (
        '<!DOCTYPE html>\n<html lang="en">\n<head>\n<meta charset="utf-8">\n'
        f"<title>{html.escape(title)}</title>\n<style>{_STYLE}</style>\n</head>\n"
        f"<body>\n{body}\n</body>\n</html>\n"
    )


_IMAGE = re.compile(r"^!\[([^\]]*)\]\([^)]*\)$")


def _blocks(lines: list[str], figures: Mapping[str, object]) -> list[str]:
    out: list[str] = []
    i = 0
    while i < len(lines):
        line = lines[i].rstrip()
        if not line:
            i += 1
        elif line.startswith("#"):
            level = min(len(line) - len(line.lstrip("#")), 3)
            out.append(f"<h{level}>{_inline(line[level:].strip())}</h{level}>")
            i += 1
        elif line.startswith("|"):
            j = _run(lines, i, lambda s: s.startswith("|"))
            out.append(_table(lines[i:j]))
            i = j
        elif line.startswith("- "):
            j = _run(lines, i, lambda s: s.startswith("- "))
            items = "".join(f"<li>{_inline(s[2:].strip())}</li>" for s in lines[i:j])
            out.append(f"<ul>{items}</ul>")
            i = j
        elif (image := _IMAGE.match(line)) is not None:
            name = image.group(1)
            if name in figures:
                out.append(_figure(name, figures[name]))
            i += 1
        else:
            j = _run(lines, i, _prose)
            out.append(f"<p>{_inline(' '.join(s.strip() for s in lines[i:j]))}</p>")
            i = j
    return out


def _prose(line: str) -> bool:
    s = line.strip()
    return bool(s) and not s.startswith(("#", "|", "- ")) and _IMAGE.match(s) is None


def _run(lines: list[str], start: int, keeps) -> int:
    """The end of the run of lines from ``start`` that ``keeps`` accepts."""
    j = start
    while j < len(lines) and keeps(lines[j].rstrip()):
        j += 1
    return j


def _cells(row: str) -> list[str]:
    return [c.strip() for c in row.strip().strip("|").split("|")]


def _table(rows: list[str]) -> str:
    head, body = _cells(rows[0]), rows[1:]
    if body and set(body[0].replace("|", "").strip()) <= set("-: "):
        body = body[1:]  # the separator row
    th = "".join(f"<th>{_inline(c)}</th>" for c in head)
    trs = "".join("<tr>" + "".join(_cell(c) for c in _cells(r)) + "</tr>" for r in body)
    return (
        f'<div class="wide"><table><thead><tr>{th}</tr></thead><tbody>{trs}</tbody></table></div>'
    )


_NUMBER = re.compile(r"^[+-]?(\d[\d,]*\.?\d*|\.\d+)([eE][+-]?\d+)?%?$")


def _cell(text: str) -> str:
    """A table cell; a number is aligned right, so that its digits line up."""
    kind = ' class="num"' if _NUMBER.match(text) else ""
    return f"<td{kind}>{_inline(text)}</td>"


def _inline(text: str) -> str:
    """Escaped text with ``code`` and **bold**."""
    parts = re.split(r"(`[^`]*`)", text)
    out = []
    for part in parts:
        if len(part) >= 2 and part.startswith("`") and part.endswith("`"):
            out.append(f"<code>{html.escape(part[1:-1])}</code>")
        else:
            out.append(re.sub(r"\*\*(.+?)\*\*", r"<strong>\1</strong>", html.escape(part)))
    return "".join(out)


def _figure(name: str, fig) -> str:
    """The figure inline: SVG, or a PNG data URI when the SVG would be over
    :data:`SVG_LIMIT` bytes."""
    svg = io.StringIO()  # without the metadata block: a date, and RDF vocabularies' URLs
    fig.savefig(svg, format="svg", metadata=dict.fromkeys(("Creator", "Date", "Format", "Type")))
    text = svg.getvalue()
    start = text.find("<svg")
    label = html.escape(name.replace("_", " "))
    if 0 <= start and len(text) <= SVG_LIMIT:
        image = text[start:]
    else:
        png = io.BytesIO()
        fig.savefig(png, format="png", dpi=110)
        data = base64.b64encode(png.getvalue()).decode()
        image = f'<img alt="{label}" src="data:image/png;base64,{data}">'
    return f'<figure id="{html.escape(name)}">{image}<figcaption>{label}</figcaption></figure>'
