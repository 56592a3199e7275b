"""MDF4 (ASAM, automotive loggers), through ``asammdf``; every block link is checked to lie
inside the file and to point forward before the library walks it."""

from __future__ import annotations

import os
import shutil
import struct
import tempfile
from pathlib import Path

import numpy as np

from ..exceptions import FileFormatError
from .base import TimeHistory, atomic_write, format_errors, library


def write_mdf(path: str | os.PathLike, history: TimeHistory) -> None:
    """MDF 4.10: one data group, every channel on the shared time master.

    Parameters
    ----------
    path : path
    history : TimeHistory
    """
    asammdf = library("asammdf", "asammdf")
    t = np.arange(history.data.shape[0]) / history.fs
    mdf = asammdf.MDF(version="4.10")
    mdf.append(
        [
            asammdf.Signal(
                history.data[:, c].copy(), t, name=history.names[c], unit=history.units[c]
            )
            for c in range(history.n_channels)
        ],
        comment="written by dfid",
    )

    def payload(fh) -> None:
        # asammdf saves to a named .mf4 file only: save beside, then copy into the
        # atomically replaced file.
        with tempfile.TemporaryDirectory(dir=Path(path).parent) as tmp:
            saved = Path(mdf.save(Path(tmp) / "data.mf4", overwrite=True))
            with saved.open("rb") as src:
                shutil.copyfileobj(src, fh)

    try:
        atomic_write(path, payload)
    finally:
        mdf.close()


#: An MDF4 block's header: its id (``##XX``), length and link count.
_MDF4_HEADER = struct.Struct("<4s4xQQ")


def _check_mdf4_links(path: str | os.PathLike) -> None:
    """Refuse an MDF4 file whose block links point outside it, or whose linked lists go
    round in a loop, before asammdf follows them (a file-history list whose next block was
    itself made it read forever, its memory growing).

    Every block reachable from the header block is read once. A block's first link is its
    list's next block (or its first child, which starts a chain that ends all the same):
    following first links must never come back. MDF 3 files (no ``##`` blocks) are left to
    asammdf.
    """
    with open(path, "rb") as fh:
        head = fh.read(64)
        if len(head) < 64 or not head.startswith(b"MDF") or head[8:9] != b"4":
            return
        size = os.fstat(fh.fileno()).st_size

        def links(address: int) -> tuple[int, ...]:
            fh.seek(address)
            raw = fh.read(_MDF4_HEADER.size)
            if len(raw) < _MDF4_HEADER.size or not raw.startswith(b"##"):
                raise FileFormatError(f"{path}: no MDF4 block at byte {address}")
            _, length, count = _MDF4_HEADER.unpack(raw)
            if length < 24 + 8 * count or address + length > size:
                raise FileFormatError(f"{path}: the block at byte {address} overruns the file")
            found = struct.unpack(f"<{count}Q", fh.read(8 * count))
            for link in found:
                if link and not 64 <= link < size:
                    raise FileFormatError(
                        f"{path}: the block at byte {address} links to byte {link}, "
                        "outside the file"
                    )
            return found

        first: dict[int, int] = {}
        todo = [64]
        while todo:
            address = todo.pop()
            if address in first:
                continue
            found = links(address)
            first[address] = found[0] if found else 0
            todo += [link for link in found if link and link not in first]
    # Each block has at most one first link: a chain that comes back is a loop.
    ends: set[int] = {0}
    for start in first:
        chain: list[int] = []
        seen: set[int] = set()
        at = start
        while at not in ends:
            if at in seen:
                raise FileFormatError(
                    f"{path}: the blocks' links go round in a loop through byte {at}"
                )
            seen.add(at)
            chain.append(at)
            at = first[at]
        ends.update(chain)


@format_errors
def read_mdf(path: str | os.PathLike, *, group: int | None = None) -> TimeHistory:
    """The channels of one MDF data group (the first with samples unless ``group``),
    evenly sampled on its time master.

    Parameters
    ----------
    path : path
    group : int, optional

    Returns
    -------
    TimeHistory
    """
    asammdf = library("asammdf", "asammdf")
    _check_mdf4_links(path)
    try:
        mdf = asammdf.MDF(str(path))
    except Exception as exc:
        raise FileFormatError(f"{path}: not a readable MDF file ({exc})") from None
    try:
        indices = range(len(mdf.groups)) if group is None else [group]
        for g in indices:
            names = [
                (ch.name, i)
                for i, ch in enumerate(mdf.groups[g].channels)
                if i != mdf.masters_db.get(g)
            ]
            if not names:
                continue
            signals = [mdf.get(name, group=g, index=i) for name, i in names]
            if not signals[0].timestamps.size:
                continue
            t = signals[0].timestamps
            step = np.diff(t)
            if step.size == 0 or np.ptp(step) > 1e-6 * step.mean():
                raise FileFormatError(f"{path}: group {g} is not evenly sampled")
            data = np.column_stack([np.asarray(s.samples, dtype=np.float64) for s in signals])
            return TimeHistory(
                data, 1.0 / float(step.mean()), [s.name for s in signals], [s.unit for s in signals]
            )
    except (IndexError, KeyError) as exc:
        raise FileFormatError(f"{path}: no such data group ({exc})") from None
    finally:
        mdf.close()
    raise FileFormatError(f"{path}: no data group with samples")
