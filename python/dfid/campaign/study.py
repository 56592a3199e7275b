"""A sweep's study report (``dfid report DIR`` on a sweep's folder): ``summary.md`` with a
table per condition and method (median and worst over seeds) and every point, and the
figures of NEE against run and of runs to the tolerance.

Points are grouped as a reader of a study would: the keys that name a seed are what the
medians run over; the method's name and its other ``method.*`` keys label a line; a key that
each method fixes (its run budget, say) belongs to the method; every other key the points
differ in is a condition, with a panel and a table of its own.
"""

from __future__ import annotations

import functools
import os
import re
from collections import Counter
from pathlib import Path

import numpy as np

from .. import plot
from ..io import atomic_write
from .sweep import ENDED, Sweep, opened, results

__all__ = ["groups", "write"]


def _is_seed(key: str) -> bool:
    return "seed" in key.split(".")[-1]


def _method_label(row: dict, keys: list[str]) -> str:
    extra = [f"{k.split('.', 1)[1]}={_show(row[k])}" for k in keys if k.startswith("method.")]
    extra = [e for e in extra if not e.startswith("name=")]
    return " ".join([str(row["method"]), *extra])


def _show(v: object) -> str:
    if v is None:
        return "default"
    if isinstance(v, float):
        return f"{v:g}"
    return str(v)


def groups(sweep: Sweep, rows: list[dict]) -> tuple[list[str], dict]:
    """The study's conditions and, per condition and method, its rows.

    Parameters
    ----------
    sweep : Sweep
    rows : list of dict
        :func:`dfid.campaign.sweep.results`' rows.

    Returns
    -------
    conditions : list of str
        The keys that make a condition.
    grouped : dict
        ``{condition label: {method label: [rows]}}``.
    """
    keys = sweep.keys
    labels = [_method_label(r, keys) for r in rows]
    bound = []
    for k in keys:
        if k.startswith("method.") or _is_seed(k):
            continue
        per_method: dict[str, set] = {}
        for label, r in zip(labels, rows, strict=True):
            per_method.setdefault(label, set()).add(repr(r[k]))
        if len(per_method) > 1 and all(len(v) == 1 for v in per_method.values()):
            bound.append(k)
    conditions = [k for k in keys if not (k.startswith("method.") or _is_seed(k) or k in bound)]
    grouped: dict[str, dict[str, list[dict]]] = {}
    for label, r in zip(labels, rows, strict=True):
        condition = ", ".join(f"{k}={_show(r[k])}" for k in conditions) or "all points"
        grouped.setdefault(condition, {}).setdefault(label, []).append(r)
    return conditions, grouped


def _median_worst(values: list, worst) -> str:
    v = [float(x) for x in values if x is not None]
    if not v:
        return "—"
    return f"{np.median(v):.1f} / {worst(v):.1f}"


def _runs_cell(rows: list[dict]) -> str:
    runs = [r["runs_to_tol"] for r in rows]
    reached = [r for r in runs if r is not None]
    if not reached:
        return f"— (0/{len(runs)})"
    median = np.median([np.inf if r is None else r for r in runs])
    worst = "—" if len(reached) < len(runs) else str(max(reached))
    med = "—" if np.isinf(median) else f"{median:g}"
    return f"{med} / {worst} ({len(reached)}/{len(runs)})"


def _curves(rows: list[dict]) -> np.ndarray:
    longest = max((len(r["nee_db"]) for r in rows), default=0)
    out = np.full((len(rows), max(longest, 1)), np.nan)
    for i, r in enumerate(rows):
        worst = [max(float(v) for v in run) for run in r["nee_db"]]
        out[i, : len(worst)] = worst
    return out


def write(folder: str | os.PathLike, out: str | os.PathLike, *, html: bool = False) -> list[Path]:
    """Write the study report of the sweep in ``folder`` to ``out``: ``summary.md`` and the
    figures, or with ``html`` one self-contained ``report.html`` (:mod:`dfid.page`).

    Parameters
    ----------
    folder : path
        The sweep's folder (``dfid sweep --out``).
    out : path
    html : bool

    Returns
    -------
    list of Path
        ``summary.md`` (or ``report.html``) first, then the figures (none without
        matplotlib).

    Raises
    ------
    SessionError
        ``folder`` holds no sweep.
    """
    sweep = opened(folder)
    rows = results(sweep, folder)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    conditions, grouped = groups(sweep, rows)
    tol = sweep.tol_db
    status = Counter(r["status"] for r in rows)
    lines = [
        f"# Study: {sweep.name}",
        "",
        f"{len(rows)} points ({', '.join(f'{n} {s}' for s, n in sorted(status.items()))}), "
        f"from `{Path(sweep.source).name}`; every point is a session in `{folder}/<point>/`, "
        "every number in `results.csv`.",
        "",
    ]
    lines += _table(sweep, grouped)
    lines += _warnings(rows)
    failed = [r for r in rows if r["status"] not in ENDED]
    if failed:
        lines += ["## Points that did not finish", ""]
        lines += [f"- `{r['point']}` ({r['status']}): {r['message'] or ''}" for r in failed]
        lines.append("")
    lines += _points(sweep, rows)
    drawn = plot.available() and any(r["nee_db"] for r in rows)
    figures = _figures(rows, grouped, tol) if drawn else {}
    if figures:
        lines += ["## Figures", ""] + [f"![{name}]({name}.png)" for name in figures]
    if html:
        from .. import page

        path = out / "report.html"
        atomic_write(path, page.render(f"dfid study {sweep.name}", lines, figures).encode())
        return [path]
    summary = out / "summary.md"
    atomic_write(summary, "\n".join(lines).encode())
    files = [summary]
    for name, fig in figures.items():
        path = out / f"{name}.png"
        atomic_write(path, functools.partial(fig.savefig, dpi=110, format="png"))
        files.append(path)
    return files


def _table(sweep: Sweep, grouped: dict) -> list[str]:
    """The study's table: per condition and method, runs to the tolerance, final and
    noise-free NEE, wall time."""
    tol = sweep.tol_db
    lines = []
    seeds = [k for k in sweep.keys if _is_seed(k)]
    if seeds:
        lines += [f"Medians and worst values are over {', '.join(f'`{k}`' for k in seeds)}.", ""]
    head = "| condition | method | points | "
    head += f"runs to {tol:g} dB (median / worst, reached) | " if tol is not None else ""
    head += "final NEE dB (median / worst) | noise-free NEE dB (median / worst) | wall s (median) |"
    lines += [head, "|" + "---|" * (head.count("|") - 1)]
    for condition, methods in grouped.items():
        for method, members in methods.items():
            cells = [condition, method, str(len(members))]
            if tol is not None:
                cells.append(_runs_cell(members))
            cells.append(_median_worst([r["final_nee_db"] for r in members], max))
            cells.append(_median_worst([r["clean_nee_db"] for r in members], max))
            walls = [r["wall_s"] for r in members if r["wall_s"] is not None]
            cells.append(f"{np.median(walls):.1f}" if walls else "—")
            lines.append("| " + " | ".join(cells) + " |")
    lines.append("")
    return lines


def _warnings(rows: list[dict]) -> list[str]:
    """One line per kind of warning: the same words with other numbers are one kind."""
    kinds: dict[str, set] = {}
    example: dict[str, str] = {}
    for r in rows:
        for w in r["warning_texts"]:
            kind = re.sub(r"-?\d+(\.\d+)?", "#", w)
            kinds.setdefault(kind, set()).add(r["point"])
            example.setdefault(kind, w)
    if not kinds:
        return []
    lines = ["## Warnings", "", "| points | warning (the first point's words) |", "|---|---|"]
    for kind, points in sorted(kinds.items(), key=lambda kv: -len(kv[1])):
        lines.append(f"| {len(points)} | {example[kind].replace('|', '/')} |")
    lines.append("")
    return lines


def _points(sweep: Sweep, rows: list[dict]) -> list[str]:
    """Every point's grid values and results."""
    shown = [*sweep.keys, "status", "runs", "runs_to_tol", "final_nee_db", "clean_nee_db"]
    lines = ["## Points", "", "| point | " + " | ".join(shown) + " |"]
    lines.append("|" + "---|" * (len(shown) + 1))
    for r in rows:
        cells = [f"`{r['point']}`"]
        for k in shown:
            v = r[k]
            cells.append(
                f"{v:.2f}"
                if isinstance(v, float) and k.endswith("_db")
                else _show(v)
                if v is not None
                else ""
            )
        lines.append("| " + " | ".join(cells) + " |")
    lines.append("")
    return lines


def _figures(rows: list[dict], grouped: dict, tol: float | None) -> dict:
    """The study's figures by file name: NEE per run, and runs to the tolerance."""
    figures = {
        "nee_per_run": plot.study_nee(
            {c: {m: _curves(v) for m, v in methods.items()} for c, methods in grouped.items()},
            tol_db=tol,
        )
    }
    if tol is not None:
        by_method: dict[str, list] = {}
        for methods in grouped.values():
            for m, members in methods.items():
                by_method.setdefault(m, []).extend(r["runs_to_tol"] for r in members)
        budget = max(len(r["nee_db"]) for r in rows)
        figures["runs_to_tol"] = plot.study_runs_to_tol(by_method, tol_db=tol, budget=budget)
    return figures
