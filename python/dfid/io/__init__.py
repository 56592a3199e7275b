"""Time-history files engineers exchange: RPC III (MTS), WAV, CSV, NPZ, UFF 58, TDMS, MDF4
and netCDF, a module each.

Every format reads into and writes from a :class:`TimeHistory`: samples ``(samples,
channels)`` float64 with ``fs``, channel names and units. Writes are atomic (a temporary file
in the same folder, flushed and fsynced, then renamed over the target and the folder
fsynced), so a crash never leaves a half-written file. Malformed files raise
:class:`~dfid.exceptions.FileFormatError` naming what is wrong.

RPC III, WAV, CSV, NPZ and UFF 58 are read and written here; TDMS, MDF4 and netCDF through
the well-kept library of each (``npTDMS``, ``asammdf``, ``h5netcdf``: ``pip install
'dfid[formats]'``), imported only when such a file is met. :func:`read` and :func:`write`
dispatch by extension. Reading never executes anything from a file.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path

from ..exceptions import ParameterError
from .base import TimeHistory, atomic_write, format_errors
from .csv import read_csv, write_csv
from .mdf import read_mdf, write_mdf
from .netcdf import read_netcdf, write_netcdf
from .npz import NPZ_EXPANSION, load_npz, read_arrays, read_npz, write_npz
from .rpc3 import INT_FULL_SCALE, read_rpc3, write_rpc3
from .tdms import read_tdms, write_tdms
from .uff import read_uff, write_uff
from .wav import read_wav, write_wav

__all__ = [
    "FORMATS",
    "INT_FULL_SCALE",
    "NPZ_EXPANSION",
    "TimeHistory",
    "atomic_write",
    "format_errors",
    "load_npz",
    "read",
    "read_arrays",
    "read_csv",
    "read_mdf",
    "read_netcdf",
    "read_npz",
    "read_rpc3",
    "read_tdms",
    "read_uff",
    "read_wav",
    "write",
    "write_csv",
    "write_mdf",
    "write_netcdf",
    "write_npz",
    "write_rpc3",
    "write_tdms",
    "write_uff",
    "write_wav",
]

FORMATS: dict[str, tuple[Callable[..., TimeHistory], Callable[..., None], tuple[str, ...]]] = {
    "rpc3": (read_rpc3, write_rpc3, (".rsp", ".drv", ".tim", ".rpc")),
    "wav": (read_wav, write_wav, (".wav",)),
    "csv": (read_csv, write_csv, (".csv",)),
    "npz": (read_npz, write_npz, (".npz",)),
    "uff": (read_uff, write_uff, (".uff", ".unv")),
    "tdms": (read_tdms, write_tdms, (".tdms",)),
    "mdf": (read_mdf, write_mdf, (".mf4", ".mdf")),
    "netcdf": (read_netcdf, write_netcdf, (".nc", ".nc4")),
}


def _format_of(path: Path, given: str | None) -> str:
    if given is not None:
        if given not in FORMATS:
            raise ParameterError(f"format must be one of {sorted(FORMATS)}, not {given!r}")
        return given
    ext = path.suffix.lower()
    for name, (_, _, exts) in FORMATS.items():
        if ext in exts:
            return name
    raise ParameterError(f"cannot tell the format of {path.name}; give format=")


def read(path: str | os.PathLike, format: str | None = None) -> TimeHistory:
    """Read a time history; the format comes from the extension unless given.

    Parameters
    ----------
    path : path
    format : {"rpc3", "wav", "csv", "npz", "uff", "tdms", "mdf", "netcdf"}, optional
        TDMS, MDF4 and netCDF need ``dfid[formats]``.

    Returns
    -------
    TimeHistory
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no file {path}")
    return FORMATS[_format_of(path, format)][0](path)


def write(
    path: str | os.PathLike, history: TimeHistory, format: str | None = None, **options
) -> None:
    """Write a time history; the format comes from the extension unless given.

    Parameters
    ----------
    path : path
    history : TimeHistory
    format : {"rpc3", "wav", "csv", "npz", "uff", "tdms", "mdf", "netcdf"}, optional
    **options
        Passed to the format's writer (e.g. ``data_type`` for RPC III).
    """
    path = Path(path)
    if not isinstance(history, TimeHistory):
        raise ParameterError(
            f"write needs a dfid.io.TimeHistory (data, fs, names, units), got "
            f"{type(history).__name__}: wrap an array as TimeHistory(data, fs)"
        )
    FORMATS[_format_of(path, format)][1](path, history, **options)
