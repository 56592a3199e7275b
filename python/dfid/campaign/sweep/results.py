"""What the points produced, as a table: ``results.csv`` (and ``results.parquet``)."""

from __future__ import annotations

import csv
import io as _io
import json
import os
from pathlib import Path

from ...io import atomic_write
from ..spec import default
from .grid import Sweep, _cell, _lookup

#: The result columns after the grid's keys, in ``results.csv``'s order.
COLUMNS = (
    "point",
    "status",
    "message",
    "runs",
    "rejected",
    "runs_to_tol",
    "final_nee_db",
    "best_run",
    "best_nee_db",
    "clean_nee_db",
    "spectral_nee_db",
    "rms_ratio_db",
    "trac",
    "pseudo_damage_ratio",
    "global_rms_db",
    "global_asd_db",
    "global_srs_db",
    "warnings",
    "wall_s",
    "attempts",
    "worker",
)


def _summary(out: Path, point_id: str) -> dict:
    f = out / "points" / f"{point_id}.json"
    try:
        return json.loads(f.read_text())
    except FileNotFoundError:
        return {"status": "pending"}
    except (OSError, json.JSONDecodeError):
        return {"status": "pending", "message": f"{f} cannot be read"}


def results(
    sweep: Sweep, out: str | os.PathLike, known: dict[str, dict] | None = None
) -> list[dict]:
    """One row per point: its grid values and what its ``points/<id>.json`` holds
    (``status`` ``"pending"`` where there is none yet).

    Parameters
    ----------
    sweep : Sweep
    out : path
        The sweep's folder.
    known : dict, optional
        Summaries already read, by point id (filled in with those read now).
    """
    out = Path(out)
    known = {} if known is None else known
    rows = []
    for point in sweep.points:
        row: dict = {k: _lookup(point.campaign, k) for k in sweep.keys}
        if point.id not in known:
            known[point.id] = _summary(out, point.id)
        summary = known[point.id]
        row.update({c: summary.get(c) for c in COLUMNS})
        row["point"] = point.id
        row["method"] = point.campaign.get("method", {}).get("name", default("method", "name"))
        row["warning_texts"] = summary.get("warnings") or []
        row["warnings"] = len(row["warning_texts"])
        row["nee_db"] = summary.get("nee_db", [])
        row["accepted"] = summary.get("accepted", [])
        rows.append(row)
    return rows


def write_results(
    sweep: Sweep, out: str | os.PathLike, known: dict[str, dict] | None = None
) -> list[Path]:
    """Write ``results.csv`` (and ``results.parquet`` when pyarrow is installed).

    Parameters
    ----------
    sweep : Sweep
    out : path
    known : dict, optional
        As :func:`results` takes it.

    Returns
    -------
    list of Path
    """
    out = Path(out)
    rows = results(sweep, out, known)
    columns = [*sweep.keys, *COLUMNS]
    buffer = _io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(columns)
    for row in rows:
        writer.writerow([_cell(row[c]) for c in columns])
    atomic_write(out / "results.csv", buffer.getvalue().encode())
    written = [out / "results.csv"]
    try:
        import pyarrow as pa  # type: ignore[import-untyped]
        import pyarrow.parquet as pq  # type: ignore[import-untyped]
    except ImportError:
        return written
    table = pa.table(
        {c: [_cell(row[c]) if c in sweep.keys else row[c] for row in rows] for c in columns}
    )
    atomic_write(out / "results.parquet", lambda fh: pq.write_table(table, fh))
    written.append(out / "results.parquet")
    return written
