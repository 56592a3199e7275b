"""The lab's exchange formats beyond RPC III, WAV, CSV and NPZ: UFF 58 (universal file,
ASCII), TDMS (National Instruments), MDF4 (ASAM, automotive loggers) and netCDF (the open
Rattlesnake controller's stream files).

UFF 58 is read and written here; TDMS, MDF4 and netCDF through the well-kept library of
each (``npTDMS``, ``asammdf``, ``h5netcdf``), imported only when such a file is met:
``pip install 'dfid[formats]'``. :func:`dfid.io.read` and :func:`dfid.io.write` dispatch
here by extension. Reading never executes anything from a file.
"""

from __future__ import annotations

import importlib
import os
import shutil
import struct
import tempfile
from pathlib import Path

import numpy as np

from .exceptions import FileFormatError, MissingDependencyError, ParameterError
from .io import TimeHistory, atomic_write, format_errors

__all__ = [
    "read_mdf",
    "read_netcdf",
    "read_tdms",
    "read_uff",
    "write_mdf",
    "write_netcdf",
    "write_tdms",
    "write_uff",
]


def _library(module: str, package: str):
    try:
        return importlib.import_module(module)
    except ImportError:
        raise MissingDependencyError(
            f"this format needs the {package} package: pip install 'dfid[formats]' "
            f"(or pip install {package})"
        ) from None


# --- UFF 58 -----------------------------------------------------------------------------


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
                block = text[i + 2 : end]
                header = block[6].split()
                ord_type, count, even = int(header[0]), int(header[1]), int(header[2])
                step = float(header[4])
                if ord_type not in (2, 4):
                    raise FileFormatError(
                        f"{path}: dataset 58 at line {i + 1} holds ordinate type {ord_type}; "
                        "only real data (2, 4) is a time history"
                    )
                values = np.array([v for line in block[11:] for v in _numbers(line)])
                if not even:  # (x, y) pairs
                    x, values = values[0::2], values[1::2]
                    spacing = np.diff(x)
                    if spacing.size and np.ptp(spacing) > 1e-6 * abs(spacing.mean()):
                        raise FileFormatError(
                            f"{path}: channel {len(channels) + 1} is unevenly sampled"
                        )
                    step = float(spacing.mean()) if spacing.size else step
                if values.size != count:
                    raise FileFormatError(
                        f"{path}: dataset 58 at line {i + 1} says {count} values but holds "
                        f"{values.size}"
                    )
                # Records 8-11 are (I10, 3I5, 2(1X, 20A1)): the units label is columns 47-66.
                label = block[8][47:67].strip()
                # dfid writes the exact rate on ID line 2 (record 7's E13.5 keeps 6 digits).
                exact = block[1].strip()
                if exact.startswith("dfid fs="):
                    fs_exact = float(exact[len("dfid fs=") :])
                    if abs(fs_exact * step - 1.0) < 1e-4:
                        step = 1.0 / fs_exact
            except (IndexError, ValueError) as exc:
                raise FileFormatError(
                    f"{path}: malformed dataset 58 at line {i + 1} ({exc})"
                ) from None
            channels.append(values)
            names.append(block[0].strip() or f"ch{len(names) + 1}")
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


# --- TDMS -------------------------------------------------------------------------------


def write_tdms(path: str | os.PathLike, history: TimeHistory, *, group: str = "dfid") -> None:
    """TDMS: one group, a channel per column with NI's waveform properties
    (``wf_increment`` s, ``wf_start_offset``, ``unit_string``).

    Parameters
    ----------
    path : path
    history : TimeHistory
    group : str
    """
    nptdms = _library("nptdms", "npTDMS")
    objects = [nptdms.GroupObject(group)]
    for c in range(history.n_channels):
        props = {
            "wf_increment": 1.0 / history.fs,
            "wf_start_offset": 0.0,
            "wf_samples": history.data.shape[0],
            "unit_string": history.units[c],
        }
        objects.append(
            nptdms.ChannelObject(group, history.names[c], history.data[:, c], properties=props)
        )

    def payload(fh) -> None:
        with nptdms.TdmsWriter(fh) as writer:
            writer.write_segment(objects)

    atomic_write(path, payload)


@format_errors
def read_tdms(path: str | os.PathLike, *, group: str | None = None) -> TimeHistory:
    """The channels of one TDMS group (the first holding data unless ``group`` is given),
    sampled evenly (``wf_increment``) and of one length.

    Parameters
    ----------
    path : path
    group : str, optional

    Returns
    -------
    TimeHistory
    """
    nptdms = _library("nptdms", "npTDMS")
    try:
        tdms = nptdms.TdmsFile.read(path)
    except Exception as exc:  # npTDMS raises ValueError, KeyError, struct errors...
        raise FileFormatError(f"{path}: not a readable TDMS file ({exc})") from None
    groups = [g for g in tdms.groups() if g.channels()]
    if group is not None:
        groups = [g for g in groups if g.name == group]
    if not groups:
        raise FileFormatError(
            f"{path}: no TDMS group with channels" + (f" named {group!r}" if group else "")
        )
    chosen = groups[0].channels()
    steps = [c.properties.get("wf_increment") for c in chosen]
    if any(s is None or float(s) <= 0 for s in steps):
        raise FileFormatError(f"{path}: a channel has no wf_increment (sample interval)")
    if np.ptp(np.array(steps, float)) > 1e-9 * float(steps[0]):
        raise FileFormatError(f"{path}: the channels have different sample intervals")
    data = [np.asarray(c[:], dtype=np.float64) for c in chosen]
    if len({d.size for d in data}) > 1:
        raise FileFormatError(f"{path}: the channels have different lengths")
    units = [str(c.properties.get("unit_string", "")) for c in chosen]
    return TimeHistory(
        np.column_stack(data), 1.0 / float(steps[0]), [c.name for c in chosen], units
    )


# --- MDF4 -------------------------------------------------------------------------------


def write_mdf(path: str | os.PathLike, history: TimeHistory) -> None:
    """MDF 4.10: one data group, every channel on the shared time master.

    Parameters
    ----------
    path : path
    history : TimeHistory
    """
    asammdf = _library("asammdf", "asammdf")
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
    asammdf = _library("asammdf", "asammdf")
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


# --- netCDF (Rattlesnake's stream layout) ---------------------------------------------


def write_netcdf(path: str | os.PathLike, history: TimeHistory) -> None:
    """netCDF-4 in the layout of Rattlesnake's streamed time data: a global ``sample_rate``,
    ``time_data (response_channels, time_samples)`` and, in the ``channels`` group, the
    channel table's ``node_number`` (the names here), ``node_direction`` and ``unit``.

    Parameters
    ----------
    path : path
    history : TimeHistory
    """
    h5netcdf = _library("h5netcdf", "h5netcdf")
    h5py = _library("h5py", "h5py")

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
    h5netcdf = _library("h5netcdf", "h5netcdf")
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
