"""RPC III, MTS's binary time-history format (``.rsp`` responses, ``.drv`` drives, ``.tim``
any): a header of 128-byte ``KEY``/``value`` records in 512-byte blocks, then the data in
groups of ``PTS_PER_GROUP`` samples per channel, channel after channel, as 16-bit integers
scaled per channel (``SCALE.CHAN_n``) or as 32-bit floats."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ..exceptions import (
    FileFormatError,
    ParameterError,
)
from .base import TimeHistory, atomic_write, format_errors

INT_FULL_SCALE = 2**15 - 16  # the integer full scale MTS software writes (32752)
_RECORD, _KEY, _BLOCK = 128, 32, 512


def write_rpc3(
    path: str | os.PathLike,
    history: TimeHistory,
    *,
    data_type: str = "SHORT_INTEGER",
    time_type: str | None = None,
    pts_per_frame: int = 1024,
    frames_per_group: int = 1,
) -> None:
    """Write an RPC III time history.

    Parameters
    ----------
    path : path
        ``.rsp``, ``.drv`` or ``.tim`` (any name is accepted).
    history : TimeHistory
    data_type : {"SHORT_INTEGER", "FLOATING_POINT"}
        16-bit integers with a per-channel scale (quantisation step ``max|x| / 32752``), or
        32-bit floats.
    time_type : {"DRIVE", "RESPONSE"}, optional
        Default from the extension: ``.drv`` is a drive, anything else a response.
    pts_per_frame : int
        Samples per frame; the record is padded with zeros to whole frames (the true length
        is in ``SAMPLES``).
    frames_per_group : int
        Frames per group; a group holds ``pts_per_frame · frames_per_group`` samples of each
        channel in turn.
    """
    path = Path(path)
    if data_type not in ("SHORT_INTEGER", "FLOATING_POINT"):
        raise ParameterError(f"data_type must be SHORT_INTEGER or FLOATING_POINT, not {data_type}")
    if time_type is None:
        time_type = "DRIVE" if path.suffix.lower() == ".drv" else "RESPONSE"
    x = history.data
    k, c = x.shape
    if pts_per_frame < 1 or frames_per_group < 1:
        raise ParameterError("pts_per_frame and frames_per_group must be at least 1")
    group = pts_per_frame * frames_per_group
    groups = -(-k // group)
    padded = np.zeros((groups * group, c))
    padded[:k] = x
    if data_type == "SHORT_INTEGER":
        peak = np.abs(x).max(axis=0)
        scale = np.where(peak > 0, peak / INT_FULL_SCALE, 1.0)
        body = np.round(padded / scale).astype("<i2")
    else:
        scale = np.ones(c)
        body = padded.astype("<f4")
    params: list[tuple[str, str]] = [
        ("FORMAT", "BINARY_IEEE_LITTLE_END"),
        ("NUM_HEADER_BLOCKS", ""),
        ("NUM_PARAMS", ""),
        ("FILE_TYPE", "TIME_HISTORY"),
        ("TIME_TYPE", time_type),
        ("DATA_TYPE", data_type),
        ("CHANNELS", str(c)),
        ("DELTA_T", repr(1.0 / history.fs)),
        ("PTS_PER_FRAME", str(pts_per_frame)),
        ("PTS_PER_GROUP", str(group)),
        ("FRAMES", str(groups * frames_per_group)),
        ("SAMPLES", str(k)),
        ("BYPASS_FILTER", "0"),
        ("HALF_FRAMES", "0"),
        ("REPEATS", "1"),
        ("INT_FULL_SCALE", str(INT_FULL_SCALE)),
        ("OPERATION", "dfid"),
    ]
    for i in range(c):
        n = i + 1
        params += [
            (f"DESC.CHAN_{n}", history.names[i]),
            (f"UNITS.CHAN_{n}", history.units[i]),
            (f"SCALE.CHAN_{n}", repr(float(scale[i]))),
            (f"LOWER_LIMIT.CHAN_{n}", repr(float(x[:, i].min()))),
            (f"UPPER_LIMIT.CHAN_{n}", repr(float(x[:, i].max()))),
            (f"MAP.CHAN_{n}", str(n)),
        ]
    blocks = -(-len(params) // (_BLOCK // _RECORD))
    params[1] = ("NUM_HEADER_BLOCKS", str(blocks))
    params[2] = ("NUM_PARAMS", str(len(params)))
    header = bytearray(blocks * _BLOCK)
    for j, (key, value) in enumerate(params):
        try:
            kb, vb = key.encode("latin-1"), value.encode("latin-1")
        except UnicodeEncodeError:
            raise ParameterError(
                f"RPC III header entry {key}={value!r} is not Latin-1, which RPC III files "
                "hold: rename the channel or unit (or write CSV, NPZ, TDMS or MDF4)"
            ) from None
        if len(kb) > _KEY or len(vb) > _RECORD - _KEY:
            raise ParameterError(f"RPC III header entry {key}={value!r} is too long")
        header[j * _RECORD : j * _RECORD + len(kb)] = kb
        header[j * _RECORD + _KEY : j * _RECORD + _KEY + len(vb)] = vb
    # Group-major, then channel, then sample: (groups, channels, group) in file order.
    data = body.reshape(groups, group, c).transpose(0, 2, 1)
    atomic_write(path, bytes(header) + data.tobytes())


def _number(params: dict, key: str, kind=float, required: bool = True):
    if key not in params:
        if required:
            raise FileFormatError(f"the RPC III header has no {key}")
        return None
    try:
        return kind(params[key])
    except ValueError:
        raise FileFormatError(f"RPC III {key} = {params[key]!r} is not a number") from None


@format_errors
def read_rpc3(path: str | os.PathLike) -> TimeHistory:
    """Read an RPC III time history (``.rsp``, ``.drv``, ``.tim``).

    Parameters
    ----------
    path : path

    Returns
    -------
    TimeHistory
        Scaled to engineering units, float64; ``header`` holds every header entry.

    Raises
    ------
    FileFormatError
        Not RPC III, an unsupported variant, a header that contradicts itself, or a file
        shorter than its header says.
    """
    raw = Path(path).read_bytes()
    params, blocks, n_params = _header(raw, path)
    layout = _layout(params, n_params, path)
    channels, group, kind = layout["channels"], layout["group"], layout["kind"]
    groups = -(-layout["total"] // group)
    size = np.dtype(layout["dtype"]).itemsize
    need = blocks * _BLOCK + groups * group * channels * size
    if len(raw) < need:
        raise FileFormatError(
            f"{path}: truncated: the header promises {need} bytes, the file has {len(raw)}"
        )
    body = np.frombuffer(
        raw, f"{layout['order']}{layout['dtype']}", groups * group * channels, blocks * _BLOCK
    )
    data = body.reshape(groups, channels, group).transpose(0, 2, 1).reshape(-1, channels)
    data = data[: layout["samples"]].astype(np.float64)
    names, units = [], []
    for i in range(1, channels + 1):
        if kind == "SHORT_INTEGER":
            data[:, i - 1] *= _number(params, f"SCALE.CHAN_{i}")
        names.append(params.get(f"DESC.CHAN_{i}", f"ch{i}"))
        units.append(params.get(f"UNITS.CHAN_{i}", ""))
    if not np.isfinite(data).all():
        raise FileFormatError(f"{path}: the data hold NaN or infinity")
    return TimeHistory(data, 1.0 / layout["dt"], names, units, header=params)


def _header(raw: bytes, path) -> tuple[dict[str, str], int, int]:
    """The header's ``KEY``/``value`` records, its block count and its parameter count."""
    if len(raw) < 3 * _RECORD:
        raise FileFormatError(f"{path}: {len(raw)} bytes is too short for an RPC III header")

    def record(j: int) -> tuple[str, str]:
        chunk = raw[j * _RECORD : (j + 1) * _RECORD]
        key = chunk[:_KEY].split(b"\0", 1)[0].decode("latin-1").strip()
        value = chunk[_KEY:].split(b"\0", 1)[0].decode("latin-1").strip()
        return key, value

    first = [record(j) for j in range(3)]
    if [k for k, _ in first] != ["FORMAT", "NUM_HEADER_BLOCKS", "NUM_PARAMS"]:
        raise FileFormatError(
            f"{path}: not an RPC III file (it must start FORMAT, NUM_HEADER_BLOCKS, NUM_PARAMS)"
        )
    params = dict(first)
    blocks = _number(params, "NUM_HEADER_BLOCKS", int)
    n_params = _number(params, "NUM_PARAMS", int)
    if blocks < 1 or n_params < 3 or n_params > blocks * _BLOCK // _RECORD:
        raise FileFormatError(f"{path}: {n_params} parameters do not fit {blocks} header blocks")
    if len(raw) < blocks * _BLOCK:
        raise FileFormatError(f"{path}: truncated inside its {blocks}-block header")
    for j in range(3, n_params):
        key, value = record(j)
        if key:
            params[key] = value
    return params, blocks, n_params


def _layout(params: dict[str, str], n_params: int, path) -> dict:
    """How the data lie, from the header, checked against itself: byte order, sample type,
    channels, sample interval, frames and groups, samples."""
    fmt = params["FORMAT"]
    order = {"BINARY_IEEE_LITTLE_END": "<", "BINARY": "<", "BINARY_IEEE_BIG_END": ">"}.get(fmt)
    if order is None:
        raise FileFormatError(f"{path}: FORMAT {fmt} is not supported (binary IEEE only)")
    if params.get("FILE_TYPE", "TIME_HISTORY") != "TIME_HISTORY":
        raise FileFormatError(f"{path}: FILE_TYPE {params['FILE_TYPE']} is not a time history")
    kind = params.get("DATA_TYPE", "SHORT_INTEGER")
    dtype = {"SHORT_INTEGER": "i2", "FLOATING_POINT": "f4"}.get(kind)
    if dtype is None:
        raise FileFormatError(f"{path}: DATA_TYPE {kind} is not supported")
    channels = _number(params, "CHANNELS", int)
    dt = _number(params, "DELTA_T")
    frame = _number(params, "PTS_PER_FRAME", int)
    group = _number(params, "PTS_PER_GROUP", int)
    frames = _number(params, "FRAMES", int)
    if channels > n_params:
        # Every channel has its own header entries (DESC.CHAN_i, SCALE.CHAN_i...): a header
        # of n parameters describes fewer than n channels, whatever CHANNELS claims.
        raise FileFormatError(
            f"{path}: CHANNELS={channels} cannot be described by {n_params} header parameters"
        )
    if channels < 1 or not dt > 0 or frame < 1 or group < frame or group % frame or frames < 1:
        raise FileFormatError(
            f"{path}: inconsistent header (CHANNELS={channels}, DELTA_T={dt}, "
            f"PTS_PER_FRAME={frame}, PTS_PER_GROUP={group}, FRAMES={frames})"
        )
    total = frames * frame
    samples = _number(params, "SAMPLES", int, required=False)
    if samples is None:
        samples = total
    if not 1 <= samples <= total:
        raise FileFormatError(f"{path}: SAMPLES={samples} exceeds FRAMES·PTS_PER_FRAME={total}")
    return {
        "order": order,
        "dtype": dtype,
        "kind": kind,
        "channels": channels,
        "dt": dt,
        "group": group,
        "total": total,
        "samples": samples,
    }
