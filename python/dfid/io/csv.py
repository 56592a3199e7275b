"""CSV: a ``time [s]`` column and one ``name [unit]`` column per channel, a row per sample."""

from __future__ import annotations

import csv
import io as _io
import os

import numpy as np

from ..exceptions import (
    FileFormatError,
)
from .base import TimeHistory, atomic_write, format_errors


def write_csv(path: str | os.PathLike, history: TimeHistory) -> None:
    """Write CSV: a ``time [s]`` column, then one ``name [unit]`` column per channel.

    Values are written with 17 significant digits, so reading gives back the same float64s.

    Parameters
    ----------
    path : path
    history : TimeHistory
    """
    buf = _io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(
        ["time [s]"] + [f"{n} [{u}]" for n, u in zip(history.names, history.units, strict=True)]
    )
    t = np.arange(history.data.shape[0]) / history.fs
    for ti, row in zip(t, history.data, strict=True):
        w.writerow([f"{ti:.17g}"] + [f"{v:.17g}" for v in row])
    atomic_write(path, buf.getvalue().encode())


@format_errors
def read_csv(path: str | os.PathLike) -> TimeHistory:
    """Read a CSV written by :func:`write_csv` (or any with a uniform time column first).

    Parameters
    ----------
    path : path

    Returns
    -------
    TimeHistory
    """
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    if len(rows) < 3 or len(rows[0]) < 2:
        raise FileFormatError(f"{path}: a CSV time history needs a header, 2 rows and 2 columns")
    head = rows[0]
    width = len(head)
    bad = next((i for i, r in enumerate(rows[1:], 2) if len(r) != width), None)
    if bad is not None:
        raise FileFormatError(f"{path}: line {bad} has {len(rows[bad - 1])} fields, not {width}")
    try:
        table = np.array(rows[1:], dtype=np.float64)
    except ValueError as exc:
        raise FileFormatError(f"{path}: a value is not a number ({exc})") from None
    t = table[:, 0]
    steps = np.diff(t)
    if not np.all(steps > 0) or np.ptp(steps) > 1e-6 * steps.mean():
        raise FileFormatError(f"{path}: the time column is not uniformly increasing")
    names, units = [], []
    for col in head[1:]:
        name, _, rest = col.partition(" [")
        names.append(name)
        units.append(rest[:-1] if rest.endswith("]") else "")
    return TimeHistory(table[:, 1:], 1.0 / float(np.mean(steps)), names, units)
