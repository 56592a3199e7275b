"""The session folder's file primitives: content hashes, NPZ bytes, and the lock that lets
one process write at a time (an ``flock`` the kernel drops when its holder dies)."""

from __future__ import annotations

import hashlib
import io as _io
import os
from pathlib import Path

import numpy as np

from ...exceptions import SessionError


def sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def npz_bytes(**arrays: object) -> bytes:
    buf = _io.BytesIO()
    np.savez(buf, **arrays)  # type: ignore[arg-type]
    return buf.getvalue()


def open_lock(path: Path) -> int:
    """A descriptor of the lock file ``path``, created if missing, never through a
    symbolic link (that would create a file wherever a folder someone sent points).

    Raises
    ------
    SessionError
        ``path`` is a symbolic link.
    """
    try:
        return os.open(path, os.O_RDWR | os.O_CREAT | getattr(os, "O_NOFOLLOW", 0), 0o644)
    except OSError:
        if path.is_symlink():
            raise SessionError(f"{path} is a symbolic link; dfid never follows one") from None
        raise


def try_lock(fd: int) -> bool:
    """Take an exclusive, non-blocking lock on ``fd``; the OS drops it when the process dies."""
    try:
        import fcntl
    except ImportError:  # Windows
        import msvcrt

        try:
            msvcrt.locking(fd, msvcrt.LK_NBLCK, 1)  # type: ignore[attr-defined]
        except OSError:
            return False
        return True
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        return False
    return True
