"""UFF 58 (universal file, ASCII): read and written here, one function record per channel."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ..exceptions import FileFormatError, ParameterError
from .base import TimeHistory, atomic_write, format_errors


def _field(text: str, width: int) -> str:
    return text[:width].ljust(width)


def write_uff(path: str | os.PathLike, history: TimeHistory) -> None:
    """UFF dataset 58 (ASCII), one per channel: a time response (function type 1), real
    double precision (ordinate type 4), evenly spaced from 0 s; the channel name is ID line
    1, the response node its index + 1, its unit the ordinate's units label.

    Parameters
    ----------
    path : path
    history : TimeHistory

    Raises
    ------
    ParameterError
        A channel's name or unit is not printable ASCII, or longer than its field (80 and
        20 characters): the file would hold another text.
    """
    for c in range(history.n_channels):
        for what, text, width in (
            ("name", history.names[c], 80),
            ("unit", history.units[c] or "NONE", 20),
        ):
            if not (text.isascii() and text.isprintable()) or len(text) > width:
                raise ParameterError(
                    f"UFF holds a channel {what} as up to {width} ASCII characters on one "
                    f"line: channel {c}'s {what} {text!r} would be altered. Rename it, or "
                    "write another format (.mf4, .tdms and .nc keep any text)"
                )
    k = history.data.shape[0]
    dt = 1.0 / history.fs
    blocks = []
    for c in range(history.n_channels):
        lines = [
            f"{-1:6d}",
            f"{58:6d}",
            _field(history.names[c], 80),
            _field(f"dfid fs={history.fs!r}", 80),
            "NONE",
            "NONE",
            "NONE",
            f"{1:5d} {0:10d}{0:5d}{0:10d} {'NONE':10s}{c + 1:10d}{1:4d} {'NONE':10s}{0:10d}{0:4d}",
            f"{4:10d}{k:10d}{1:10d}{0.0:13.5e}{dt:13.5e}{0.0:13.5e}",
            f"{17:10d}{0:5d}{0:5d}{0:5d} {_field('Time', 20)} {_field('s', 20)}",
            f"{0:10d}{0:5d}{0:5d}{0:5d} {_field(history.names[c], 20)} "
            f"{_field(history.units[c] or 'NONE', 20)}",
            f"{0:10d}{0:5d}{0:5d}{0:5d} {_field('NONE', 20)} {_field('NONE', 20)}",
            f"{0:10d}{0:5d}{0:5d}{0:5d} {_field('NONE', 20)} {_field('NONE', 20)}",
        ]
        values = history.data[:, c]
        for start in range(0, k, 4):
            lines.append("".join(f"{v:20.12e}" for v in values[start : start + 4]))
        lines.append(f"{-1:6d}")
        blocks.append("\n".join(lines))
    atomic_write(path, ("\n".join(blocks) + "\n").encode("ascii"))


def _numbers(line: str) -> list[float]:
    return [float(v.replace("D", "E").replace("d", "e")) for v in line.split()]


@format_errors
def read_uff(path: str | os.PathLike) -> TimeHistory:
    """Every dataset 58 of a UFF file (ASCII) as one time history: the channels must share
    their length and their even sample interval. Other datasets are skipped.

    Parameters
    ----------
    path : path

    Returns
    -------
    TimeHistory
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="ascii", errors="replace").splitlines()
    except OSError as exc:
        raise FileFormatError(f"{path}: {exc}") from None
    channels: list[np.ndarray] = []
    names: list[str] = []
    units: list[str] = []
    steps: list[float] = []
    i = 0
    while i < len(text):
        if text[i].strip() != "-1":
            i += 1
            continue
        kind = text[i + 1].strip() if i + 1 < len(text) else ""
        end = next((j for j in range(i + 2, len(text)) if text[j].strip() == "-1"), None)
        if end is None:
            raise FileFormatError(f"{path}: a dataset at line {i + 1} has no closing -1")
        if kind.split()[:1] == ["58"]:
            try:
                values, step, label = _dataset_58(text[i + 2 : end], path, i + 1, len(channels))
            except (IndexError, ValueError) as exc:
                raise FileFormatError(
                    f"{path}: malformed dataset 58 at line {i + 1} ({exc})"
                ) from None
            channels.append(values)
            names.append(text[i + 2].strip() or f"ch{len(names) + 1}")
            units.append("" if label.upper() == "NONE" else label)
            steps.append(step)
        i = end + 1
    if not channels:
        raise FileFormatError(f"{path}: no dataset 58 (time history) in the file")
    if len({c.size for c in channels}) > 1:
        raise FileFormatError(f"{path}: the channels have different lengths")
    if np.ptp(steps) > 1e-9 * max(steps) or steps[0] <= 0:
        raise FileFormatError(f"{path}: the channels have different or no sample intervals")
    return TimeHistory(np.column_stack(channels), 1.0 / steps[0], names, units)


def _dataset_58(block: list[str], path, line: int, before: int) -> tuple[np.ndarray, float, str]:
    """One dataset 58's values, sample interval (s) and units label; ``line`` is where it
    starts, ``before`` the channels read before it."""
    header = block[6].split()
    ord_type, count, even = int(header[0]), int(header[1]), int(header[2])
    step = float(header[4])
    if ord_type not in (2, 4):
        raise FileFormatError(
            f"{path}: dataset 58 at line {line} holds ordinate type {ord_type}; "
            "only real data (2, 4) is a time history"
        )
    values = np.array([v for text in block[11:] for v in _numbers(text)])
    if not even:  # (x, y) pairs
        x, values = values[0::2], values[1::2]
        spacing = np.diff(x)
        if spacing.size and np.ptp(spacing) > 1e-6 * abs(spacing.mean()):
            raise FileFormatError(f"{path}: channel {before + 1} is unevenly sampled")
        step = float(spacing.mean()) if spacing.size else step
    if values.size != count:
        raise FileFormatError(
            f"{path}: dataset 58 at line {line} says {count} values but holds {values.size}"
        )
    # Records 8-11 are (I10, 3I5, 2(1X, 20A1)): the units label is columns 47-66.
    label = block[8][47:67].strip()
    # dfid writes the exact rate on ID line 2 (record 7's E13.5 keeps 6 digits).
    exact = block[1].strip()
    if exact.startswith("dfid fs="):
        fs_exact = float(exact[len("dfid fs=") :])
        if abs(fs_exact * step - 1.0) < 1e-4:
            step = 1.0 / fs_exact
    return values, step, label
