"""NPZ: numpy's zip of arrays, read without unpickling and with every member's size checked
against its claim before it is read."""

from __future__ import annotations

import math
import os
import zipfile
from collections.abc import Sequence

import numpy as np

from ..exceptions import (
    FileFormatError,
)
from .base import TimeHistory, atomic_write, format_errors


def write_npz(path: str | os.PathLike, history: TimeHistory) -> None:
    """Write NPZ: ``data``, ``fs``, ``names``, ``units`` (no pickled objects).

    Parameters
    ----------
    path : path
    history : TimeHistory
    """
    atomic_write(
        path,
        lambda fh: np.savez(
            fh,
            data=history.data,
            fs=np.float64(history.fs),
            names=np.array(history.names, dtype=str),
            units=np.array(history.units, dtype=str),
        ),
    )


@format_errors
def read_npz(path: str | os.PathLike) -> TimeHistory:
    """Read an NPZ written by :func:`write_npz`, never unpickling.

    Parameters
    ----------
    path : path

    Returns
    -------
    TimeHistory
    """
    z = load_npz(path, ("data", "fs", "names", "units"))
    missing = {"data", "fs"} - set(z)
    if missing:
        raise FileFormatError(f"{path}: the NPZ lacks {sorted(missing)}")
    names = z["names"].tolist() if "names" in z else ()
    units = z["units"].tolist() if "units" in z else ()
    return TimeHistory(z["data"], float(z["fs"]), names, units)


@format_errors
def read_arrays(
    path: str | os.PathLike, keys: Sequence[str], *, optional: Sequence[str] = ()
) -> dict[str, np.ndarray]:
    """The arrays ``keys`` of an NPZ archive, every one of them, and those of ``optional``
    it holds, read as :func:`load_npz` reads (bounded, never unpickled): what a session, a
    model file or a run file holds.

    Parameters
    ----------
    path : path
    keys : sequence of str
    optional : sequence of str

    Returns
    -------
    dict of str to ndarray

    Raises
    ------
    FileFormatError
        The file is no NPZ, claims more than it holds, or lacks one of ``keys``.
    """
    z = load_npz(path, [*keys, *optional])
    missing = [k for k in keys if k not in z]
    if missing:
        raise FileFormatError(f"{path}: the NPZ lacks {missing}")
    return z


#: The most a compressed NPZ member may expand over its compressed size (real signals
#: compress 1-3 times; a decompression bomb, a thousand).
NPZ_EXPANSION = 64


def load_npz(path: str | os.PathLike, keys: Sequence[str]) -> dict[str, np.ndarray]:
    """The arrays ``keys`` of an NPZ archive (those present), checked before anything is
    reserved: no object arrays (never unpickled), each array no larger than its member
    holds, and a compressed member expanding at most :data:`NPZ_EXPANSION` times
    (beyond 64 MiB).

    Parameters
    ----------
    path : path
    keys : sequence of str

    Returns
    -------
    dict of str to ndarray
    """
    out = {}
    with zipfile.ZipFile(path) as archive:
        for info in archive.infolist():
            key = info.filename[:-4] if info.filename.endswith(".npy") else info.filename
            if key not in keys:
                continue
            if info.file_size > max(NPZ_EXPANSION * info.compress_size, 64 << 20):
                raise FileFormatError(
                    f"{path}: {info.filename} expands {info.compress_size} bytes to "
                    f"{info.file_size}: refused as a decompression bomb"
                )
            with archive.open(info) as fp:
                version = np.lib.format.read_magic(fp)
                if version == (1, 0):
                    shape, _, dtype = np.lib.format.read_array_header_1_0(fp)
                elif version == (2, 0):
                    shape, _, dtype = np.lib.format.read_array_header_2_0(fp)
                else:
                    raise FileFormatError(f"{path}: {info.filename}: NPY version {version}")
            if dtype.hasobject:
                raise FileFormatError(f"{path}: {info.filename} holds objects; never unpickled")
            claimed = math.prod(int(n) for n in shape) * dtype.itemsize  # exact: no overflow
            if claimed > info.file_size:
                raise FileFormatError(
                    f"{path}: {info.filename} claims {claimed} bytes of data in a "
                    f"{info.file_size}-byte member"
                )
            with archive.open(info) as fp:
                out[key] = np.lib.format.read_array(fp, allow_pickle=False)
    return out
