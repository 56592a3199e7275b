"""What every format shares: the :class:`TimeHistory` it reads into and writes from,
the atomic write, the wrapper that turns a reader's failures into
:class:`~dfid.exceptions.FileFormatError`, and the import of an optional library."""

from __future__ import annotations

import functools
import importlib
import os
import tempfile
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import BinaryIO, TypeVar

import numpy as np

from .._arrays import as_signal, positive_float
from ..exceptions import (
    DfidError,
    FileFormatError,
    MissingDependencyError,
    ShapeError,
)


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
    file stays the ``OSError`` it is.

    Parameters
    ----------
    reader : callable
        ``reader(path, *args, **kwargs) -> TimeHistory``, or any value read from ``path``.
    """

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


def library(module: str, package: str):
    """``import module``, or the exception that says which extra to install."""
    try:
        return importlib.import_module(module)
    except ImportError:
        raise MissingDependencyError(
            f"this format needs the {package} package: pip install 'dfid[formats]' "
            f"(or pip install {package})"
        ) from None
