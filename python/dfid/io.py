"""Time-history files engineers exchange: RPC III (MTS), WAV, CSV and NPZ.

Every format reads into and writes from a :class:`TimeHistory`: samples ``(samples,
channels)`` float64 with ``fs``, channel names and units. Writes are atomic (a temporary file
in the same folder, flushed and fsynced, then renamed over the target and the folder
fsynced), so a crash never leaves a half-written file. Malformed files raise
:class:`~dfid.exceptions.FileFormatError` naming what is wrong.

RPC III is MTS's binary time-history format (``.rsp`` responses, ``.drv`` drives, ``.tim``
any): a header of 128-byte ``KEY``/``value`` records in 512-byte blocks, then the data in
groups of ``PTS_PER_GROUP`` samples per channel, channel after channel, as 16-bit integers
scaled per channel (``SCALE.CHAN_n``) or as 32-bit floats.
"""

from __future__ import annotations

import csv
import functools
import io as _io
import math
import os
import struct
import tempfile
import zipfile
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import BinaryIO, TypeVar

import numpy as np

from ._arrays import as_signal, positive_float
from .exceptions import (
    DfidError,
    FileFormatError,
    MissingDependencyError,
    ParameterError,
    ShapeError,
)

__all__ = [
    "FORMATS",
    "TimeHistory",
    "atomic_write",
    "read",
    "read_csv",
    "read_arrays",
    "read_npz",
    "read_rpc3",
    "read_wav",
    "write",
    "write_csv",
    "write_npz",
    "write_rpc3",
    "write_wav",
]

INT_FULL_SCALE = 2**15 - 16  # the integer full scale MTS software writes (32752)
_RECORD, _KEY, _BLOCK = 128, 32, 512


@dataclass
class TimeHistory:
    """A multichannel record with its sample rate, channel names and units.

    Parameters
    ----------
    data : array_like, shape (samples, channels)
    fs : float
        Sample rate (Hz).
    names, units : sequence of str, optional
        One per channel (default, also when empty: ``ch1``, ``ch2``... and empty units).
    header : dict, optional
        What the file's header said beyond these (RPC III keys and values, as text).
    """

    data: np.ndarray
    fs: float
    names: Sequence[str] = ()
    units: Sequence[str] = ()
    header: dict = field(default_factory=dict, repr=False)

    def __post_init__(self) -> None:
        self.data = as_signal(self.data, "data")
        self.fs = positive_float(self.fs, "fs")
        c = self.data.shape[1]
        # None or empty: the defaults.
        self.names = tuple(self.names) if self.names else tuple(f"ch{i + 1}" for i in range(c))
        self.units = tuple(self.units) if self.units else ("",) * c
        for what, vals in (("names", self.names), ("units", self.units)):
            if len(vals) != c:
                raise ShapeError(f"{what} has {len(vals)} entries for {c} channels")

    @property
    def n_channels(self) -> int:
        return self.data.shape[1]

    @property
    def duration(self) -> float:
        """Seconds."""
        return self.data.shape[0] / self.fs


def _umask() -> int:
    """The process's umask, read without changing it where the OS tells it."""
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except OSError:
        pass
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def atomic_write(path: str | os.PathLike, payload: bytes | Callable[[BinaryIO], None]) -> None:
    """Write ``payload`` to ``path`` so that a crash leaves either the old file or the new;
    the file's mode is what the umask gives a new file (0644 under umask 022).

    Parameters
    ----------
    path : path
    payload : bytes or callable
        The bytes, or a function that writes them to the (seekable, readable) file it is
        given, so that a large file never has to sit in memory whole first.
    """
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        if hasattr(os, "fchmod"):  # mkstemp makes 0600; a file is as others' umask allows
            os.fchmod(fd, 0o666 & ~_umask())
        with os.fdopen(fd, "w+b") as fh:  # readable too: HDF5 reads back what it writes
            if callable(payload):
                payload(fh)
            else:
                fh.write(payload)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    if os.name == "nt":  # Windows cannot open a folder to fsync it
        return
    dirfd = os.open(path.parent, os.O_RDONLY)
    try:
        os.fsync(dirfd)
    finally:
        os.close(dirfd)


_Read = TypeVar("_Read")


def format_errors(reader: Callable[..., _Read]) -> Callable[..., _Read]:
    """Make every failure of ``reader`` on a malformed file a :class:`FileFormatError`
    naming the file: a reader that meets bytes it cannot parse raises whatever the
    underlying parser raises (``BadZipFile``, ``EOFError``, ``UnicodeDecodeError``,
    ``struct.error``...), and callers are promised one exception. A missing or unreadable
    file stays the ``OSError`` it is."""

    @functools.wraps(reader)
    def read(path, *args, **kwargs):
        try:
            return reader(path, *args, **kwargs)
        except DfidError as exc:
            if isinstance(exc, (FileFormatError, MissingDependencyError)):
                raise
            raise FileFormatError(f"{path}: {exc}") from None  # e.g. a rate of 0 Hz
        except (FileNotFoundError, PermissionError, IsADirectoryError):
            raise
        except MemoryError:
            raise FileFormatError(f"{path}: claims more data than memory holds") from None
        except Exception as exc:
            detail = f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__
            raise FileFormatError(f"{path}: malformed ({detail})") from None

    return read


# --- RPC III -------------------------------------------------------------------------------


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
    groups = -(-total // group)
    size = np.dtype(dtype).itemsize
    need = blocks * _BLOCK + groups * group * channels * size
    if len(raw) < need:
        raise FileFormatError(
            f"{path}: truncated: the header promises {need} bytes, the file has {len(raw)}"
        )
    body = np.frombuffer(raw, f"{order}{dtype}", groups * group * channels, blocks * _BLOCK)
    data = body.reshape(groups, channels, group).transpose(0, 2, 1).reshape(-1, channels)
    data = data[:samples].astype(np.float64)
    names, units = [], []
    for i in range(1, channels + 1):
        if kind == "SHORT_INTEGER":
            data[:, i - 1] *= _number(params, f"SCALE.CHAN_{i}")
        names.append(params.get(f"DESC.CHAN_{i}", f"ch{i}"))
        units.append(params.get(f"UNITS.CHAN_{i}", ""))
    if not np.isfinite(data).all():
        raise FileFormatError(f"{path}: the data hold NaN or infinity")
    return TimeHistory(data, 1.0 / dt, names, units, header=params)


# --- WAV, CSV, NPZ -------------------------------------------------------------------------


def write_wav(path: str | os.PathLike, history: TimeHistory, *, subtype: str = "float32") -> None:
    """Write a WAV file (the acoustic case); names and units are not kept.

    Parameters
    ----------
    path : path
    history : TimeHistory
        Its sample rate is rounded to whole hertz, as WAV requires.
    subtype : {"float32", "int16"}
        IEEE float samples in the record's own unit, or 16-bit PCM, which requires the
        data within ±1 (full scale).
    """
    from scipy.io import wavfile

    fs = int(round(history.fs))
    if fs != history.fs:
        raise ParameterError(f"WAV needs a whole-hertz sample rate, not {history.fs}")
    x = history.data
    if subtype == "float32":
        body = x.astype(np.float32)
    elif subtype == "int16":
        if np.abs(x).max() > 1.0:
            raise ParameterError("int16 WAV needs data within ±1 full scale")
        body = np.round(x * 32767).astype(np.int16)
    else:
        raise ParameterError(f"subtype must be 'float32' or 'int16', not {subtype!r}")
    buf = _io.BytesIO()
    wavfile.write(buf, fs, body)
    atomic_write(path, buf.getvalue())


@format_errors
def read_wav(path: str | os.PathLike) -> TimeHistory:
    """Read a WAV file; integer PCM is scaled to ±1 full scale, float kept as stored.

    Parameters
    ----------
    path : path

    Returns
    -------
    TimeHistory
    """
    from scipy.io import wavfile

    _check_riff(Path(path))
    try:
        fs, x = wavfile.read(path)
    except ValueError as exc:
        raise FileFormatError(f"{path}: not a readable WAV file ({exc})") from None
    full = {np.dtype(np.int16): 32767.0, np.dtype(np.int32): 2147483647.0}
    if x.dtype == np.uint8:
        data = (x.astype(np.float64) - 128.0) / 127.0
    elif x.dtype in full:
        data = x.astype(np.float64) / full[x.dtype]
    else:
        data = x.astype(np.float64)
    return TimeHistory(data, float(fs))


def _check_riff(path: Path) -> None:
    """Walk a WAV file's chunks: each must fit in the file, so that no header can make the
    reader reserve more than the file holds."""
    size = path.stat().st_size
    with open(path, "rb") as fh:
        head = fh.read(12)
        if len(head) < 12 or head[:4] not in (b"RIFF", b"RIFX") or head[8:12] != b"WAVE":
            raise FileFormatError(f"{path}: not a RIFF WAVE file")
        order = "<" if head[:4] == b"RIFF" else ">"
        pos, seen = 12, set()
        while pos + 8 <= size:
            fh.seek(pos)
            cid, n = struct.unpack(f"{order}4sI", fh.read(8))
            if pos + 8 + n > size:
                raise FileFormatError(
                    f"{path}: its {cid!r} chunk claims {n} bytes at byte {pos}, but the file "
                    f"holds {size - pos - 8} after it"
                )
            if cid == b"fmt ":
                fmt = fh.read(min(n, 16))
                if len(fmt) < 16:
                    raise FileFormatError(f"{path}: its fmt chunk is too short")
                channels, rate = struct.unpack(f"{order}HI", fmt[2:8])
                bits = struct.unpack(f"{order}H", fmt[14:16])[0]
                if channels < 1 or rate < 1 or bits not in (8, 16, 24, 32, 64):
                    raise FileFormatError(
                        f"{path}: {channels} channels at {rate} Hz, {bits} bits: not a WAV "
                        "time history"
                    )
            seen.add(cid)
            pos += 8 + n + (n & 1)
        if not {b"fmt ", b"data"} <= seen:
            raise FileFormatError(f"{path}: a WAV file needs fmt and data chunks")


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


def _lazy(name: str) -> Callable[..., object]:
    """A reader or writer of :mod:`dfid.formats`, imported on first use."""

    def call(*args, **kwargs):
        from . import formats

        return getattr(formats, name)(*args, **kwargs)

    call.__name__ = name
    return call


FORMATS: dict[str, tuple[Callable[..., TimeHistory], Callable[..., None], tuple[str, ...]]] = {
    "rpc3": (read_rpc3, write_rpc3, (".rsp", ".drv", ".tim", ".rpc")),
    "wav": (read_wav, write_wav, (".wav",)),
    "csv": (read_csv, write_csv, (".csv",)),
    "npz": (read_npz, write_npz, (".npz",)),
    "uff": (_lazy("read_uff"), _lazy("write_uff"), (".uff", ".unv")),  # type: ignore[dict-item]
    "tdms": (_lazy("read_tdms"), _lazy("write_tdms"), (".tdms",)),  # type: ignore[dict-item]
    "mdf": (_lazy("read_mdf"), _lazy("write_mdf"), (".mf4", ".mdf")),  # type: ignore[dict-item]
    "netcdf": (_lazy("read_netcdf"), _lazy("write_netcdf"), (".nc", ".nc4")),  # type: ignore[dict-item]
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
        UFF 58, TDMS, MDF4 and netCDF (:mod:`dfid.formats`) need ``dfid[formats]``.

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
