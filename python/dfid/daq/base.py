"""What every DAQ rig does before it plays: check the drive's shape, values and limits."""

from __future__ import annotations

import importlib
from types import ModuleType

import numpy as np

from .._arrays import as_signal
from ..exceptions import DaqError
from ..limits import DriveLimits


def load_driver(module: str, hint: str) -> ModuleType:
    """Import a hardware driver package, or raise :class:`~dfid.exceptions.DaqError` with
    ``hint`` (what to install). ``OSError`` counts as missing: a binding whose native
    library (PortAudio, WaveForms) is absent fails that way."""
    try:
        return importlib.import_module(module)
    except (ImportError, OSError) as exc:
        raise DaqError(hint) from exc


def driver_available(module: str) -> bool:
    """Whether :func:`load_driver` would succeed for ``module``."""
    try:
        load_driver(module, "")
    except DaqError:
        return False
    return True


def checked_drive(
    drive: object, n_inputs: int, limits: DriveLimits | None = None, fs: float | None = None
) -> np.ndarray:
    """``drive`` as float64 ``(samples, n_inputs)``, finite and within ``limits``.

    Raises :class:`~dfid.exceptions.ShapeError`, :class:`~dfid.exceptions.NonFiniteError` or
    :class:`~dfid.exceptions.DriveLimitError`; a rig calls this before anything reaches its
    hardware, so a drive over the limits is refused even when the caller bypassed
    :func:`dfid.replicate`.
    """
    u = as_signal(drive, "drive", n_inputs)
    if limits is not None:
        if fs is None:
            raise ValueError("fs is needed to check the rate limit")
        limits.check(u, fs)
    return u
