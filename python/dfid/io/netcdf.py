"""netCDF in the open Rattlesnake controller's stream layout, through ``h5netcdf``."""

from __future__ import annotations

import os
import struct

import numpy as np

from ..exceptions import FileFormatError
from .base import TimeHistory, atomic_write, format_errors, library


def write_netcdf(path: str | os.PathLike, history: TimeHistory) -> None:
    """netCDF-4 in the layout of Rattlesnake's streamed time data: a global ``sample_rate``,
    ``time_data (response_channels, time_samples)`` and, in the ``channels`` group, the
    channel table's ``node_number`` (the names here), ``node_direction`` and ``unit``.

    Parameters
    ----------
    path : path
    history : TimeHistory
    """
    h5netcdf = library("h5netcdf", "h5netcdf")
    h5py = library("h5py", "h5py")

    def payload(fh) -> None:
        with h5netcdf.File(fh, "w") as f:
            f.attrs["sample_rate"] = history.fs
            f.dimensions = {
                "response_channels": history.n_channels,
                "time_samples": history.data.shape[0],
            }
            var = f.create_variable("time_data", ("response_channels", "time_samples"), "f8")
            var[...] = history.data.T
            g = f.create_group("channels")
            for label, values in (
                ("node_number", history.names),
                ("node_direction", ("",) * history.n_channels),
                ("unit", history.units),
            ):
                v = g.create_variable(label, ("response_channels",), h5py.string_dtype())
                v[...] = np.array(values, dtype=object)

    atomic_write(path, payload)


def _check_vlen_strings(path: str | os.PathLike, dataset) -> None:
    """Refuse a variable-length string dataset whose references lead nowhere.

    HDF5 keeps such strings in a global heap collection ("GCOL") and the dataset holds
    (length, collection address, object index) for each; a reference past the file's end,
    to an object the collection does not hold, or a collection whose closing free space does
    not fill it, sends the HDF5 library into a loop it never leaves (a mutation fuzz found
    all three). A contiguous dataset's references are read
    from the file and followed here first; other layouts are left to HDF5.
    """
    if dataset.dtype.kind != "O":
        return
    offset = dataset.id.get_offset()
    count = int(np.prod(dataset.shape))
    if offset is None or count == 0:
        return
    import mmap

    with open(path, "rb") as fh, mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ) as raw:
        if offset + 16 * count > len(raw):
            raise FileFormatError(f"{path}: {dataset.name} lies past the end of the file")
        collections: dict[int, dict[int, int]] = {}
        for i in range(count):
            length, address, index = struct.unpack_from("<IQI", raw, offset + 16 * i)
            if length == 0 and address == 0:
                continue  # an empty string
            if address not in collections:
                collections[address] = _heap_objects(raw, address, path)
            held = collections[address].get(index)
            if held is None or held < length:
                raise FileFormatError(
                    f"{path}: {dataset.name} names a string the file's heap does not hold"
                )


def _check_heaps(path: str | os.PathLike) -> None:
    """Walk every HDF5 global heap collection in the file (where variable-length strings and
    dimension lists live) before HDF5 does: a damaged one sends the library into a loop."""
    import mmap

    with open(path, "rb") as fh:
        if os.fstat(fh.fileno()).st_size < 16:
            return  # too short for a heap; h5netcdf says what it is
        with mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ) as raw:
            at = raw.find(b"GCOL")
            while at != -1:
                # version 1, three reserved zero bytes: a collection, not data that happens
                # to spell its signature
                if raw[at + 4 : at + 8] == b"\x01\x00\x00\x00":
                    _heap_objects(raw, at, path)
                at = raw.find(b"GCOL", at + 4)


def _heap_objects(raw, address: int, path: str | os.PathLike) -> dict[int, int]:
    """The objects (index: size) of the HDF5 global heap collection at ``address`` in
    ``raw`` (bytes or a memory map)."""
    if address + 16 > len(raw) or raw[address : address + 4] != b"GCOL":
        raise FileFormatError(f"{path}: a string heap reference points outside the heap")
    (size,) = struct.unpack_from("<Q", raw, address + 8)
    end = address + size
    if size < 16 or end > len(raw):
        raise FileFormatError(f"{path}: a string heap runs past the end of the file")
    objects: dict[int, int] = {}
    pos = address + 16
    while pos + 16 <= end:
        index, _, _, length = struct.unpack_from("<HHIQ", raw, pos)
        if index == 0:  # the free space closes the collection, and fills the rest of it
            if length != end - pos:
                raise FileFormatError(f"{path}: a string heap's free space is damaged")
            break
        if pos + 16 + length > end:
            raise FileFormatError(f"{path}: a string heap object runs past its heap")
        objects[index] = length
        pos += 16 + (length + 7) // 8 * 8
    return objects


@format_errors
def read_netcdf(path: str | os.PathLike) -> TimeHistory:
    """A netCDF time history in Rattlesnake's stream layout (see :func:`write_netcdf`):
    channel names from ``node_number`` and ``node_direction``, units from ``unit``.

    Parameters
    ----------
    path : path

    Returns
    -------
    TimeHistory
    """
    h5netcdf = library("h5netcdf", "h5netcdf")
    _check_heaps(path)
    try:
        f = h5netcdf.File(path, "r")
    except Exception as exc:
        raise FileFormatError(f"{path}: not a readable netCDF-4 file ({exc})") from None
    with f:
        if "time_data" not in f.variables:
            raise FileFormatError(
                f"{path}: no time_data variable: not a Rattlesnake-style time history"
            )
        if "sample_rate" not in f.attrs:
            raise FileFormatError(f"{path}: no sample_rate attribute")
        data = np.asarray(f.variables["time_data"][...], dtype=np.float64).T
        fs = float(np.asarray(f.attrs["sample_rate"]).ravel()[0])
        c = data.shape[1]

        def column(label: str) -> list[str]:
            group = f.groups.get("channels")
            if group is None or label not in group.variables:
                return [""] * c
            _check_vlen_strings(path, group.variables[label]._h5ds)
            values = np.asarray(group.variables[label][...]).ravel()
            return [v.decode() if isinstance(v, bytes) else str(v) for v in values]

        nodes, directions, units = column("node_number"), column("node_direction"), column("unit")
    names = [
        f"{n}{d}".strip() or f"ch{i + 1}"
        for i, (n, d) in enumerate(zip(nodes, directions, strict=True))
    ]
    return TimeHistory(data, fs, names, units)
