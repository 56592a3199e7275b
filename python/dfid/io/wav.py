"""WAV: written as 32-bit float or 16-bit PCM; integer PCM read is scaled to ±1 full scale."""

from __future__ import annotations

import io as _io
import os
import struct
from pathlib import Path

import numpy as np

from ..exceptions import (
    FileFormatError,
    ParameterError,
)
from .base import TimeHistory, atomic_write, format_errors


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
