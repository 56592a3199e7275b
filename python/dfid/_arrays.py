"""Argument checks shared by every public entry point: arrays in, clear errors out."""

from __future__ import annotations

import numbers
import os
import sys
import types
import warnings

import numpy as np

from .exceptions import NonFiniteError, ParameterError, ShapeError


def as_float_array(value: object, name: str, ndim: int | tuple[int, ...]) -> np.ndarray:
    """``value`` as a C-contiguous float64 array of rank ``ndim``, finite and non-empty."""
    try:
        arr = np.asarray(value)
    except (TypeError, ValueError) as exc:  # ragged lists
        raise ShapeError(f"{name} is not a rectangular array: {exc}") from None
    if arr.dtype == object or np.iscomplexobj(arr) or arr.dtype.kind not in "biuf":
        raise ShapeError(f"{name} must hold real numbers, got dtype {arr.dtype}")
    ranks = (ndim,) if isinstance(ndim, int) else ndim
    if arr.ndim not in ranks:
        want = " or ".join(str(r) for r in ranks)
        raise ShapeError(f"{name} must have {want} dimensions, got shape {arr.shape}")
    if arr.size == 0:
        raise ShapeError(f"{name} is empty (shape {arr.shape})")
    arr = np.ascontiguousarray(arr, dtype=np.float64)
    if not np.isfinite(arr).all():
        bad = np.argwhere(~np.isfinite(arr))[0]
        raise NonFiniteError(
            f"{name} holds {arr[tuple(bad)]} at index {tuple(int(i) for i in bad)}"
        )
    return arr


def as_signal(value: object, name: str, channels: int | None = None) -> np.ndarray:
    """A time series as ``(samples, channels)`` float64; a 1-D array is one channel."""
    arr = as_float_array(value, name, (1, 2))
    if arr.ndim == 1:
        arr = arr[:, None]
    if channels is not None and arr.shape[1] != channels:
        raise ShapeError(
            f"{name} has {arr.shape[1]} channel(s) but {channels} were expected "
            f"(shape {arr.shape}; time runs down the rows)"
        )
    return arr


def same_length(a: np.ndarray, b: np.ndarray, name_a: str, name_b: str) -> None:
    if a.shape[0] != b.shape[0]:
        raise ShapeError(f"{name_a} has {a.shape[0]} samples but {name_b} has {b.shape[0]}")


def _physical_memory() -> int:
    try:
        return int(os.sysconf("SC_PAGE_SIZE")) * int(os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):  # not POSIX: no bound known
        return 1 << 62


def check_memory(nbytes: float, what: str) -> None:
    """Refuse, before anything is reserved, work that needs more memory than the machine
    has: a ``ParameterError`` naming the sizes instead of an allocation that aborts the
    process.

    Parameters
    ----------
    nbytes : float
        What the work needs (bytes), as Python numbers (no overflow).
    what : str
        The work and the sizes that drive it, for the message.
    """
    have = _physical_memory()
    if nbytes > have:
        raise ParameterError(
            f"{what} needs {nbytes / 2**30:.3g} GiB, more than this machine's "
            f"{have / 2**30:.3g} GiB"
        )


def positive_int(value: object, name: str) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise ParameterError(f"{name} must be a whole number, got {value!r}")
    if value <= 0:
        raise ParameterError(f"{name} must be at least 1, got {value}")
    return int(value)


def positive_float(value: object, name: str, *, allow_zero: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ParameterError(f"{name} must be a real number, got {value!r}")
    v = float(value)
    if not np.isfinite(v):
        raise NonFiniteError(f"{name} must be finite, got {v}")
    if v < 0 or (v == 0 and not allow_zero):
        bound = "≥ 0" if allow_zero else "> 0"
        raise ParameterError(f"{name} must be {bound}, got {v}")
    return v


def unit_interval(value: object, name: str) -> float:
    """``value`` as a float in (0, 1]."""
    v = positive_float(value, name)
    if v > 1:
        raise ParameterError(f"{name} must be in (0, 1], got {v}")
    return v


def warn_user(message: str, category: type[Warning]) -> None:
    """Warn with the warning pointing at the first frame outside dfid: the user's call."""
    package = os.path.dirname(os.path.abspath(__file__)) + os.sep
    frame: types.FrameType | None = sys._getframe(1)
    level = 2  # 1 is this function, 2 its caller
    while frame is not None and os.path.abspath(frame.f_code.co_filename).startswith(package):
        frame, level = frame.f_back, level + 1
    warnings.warn(message, category, stacklevel=level)


def rng_from(seed: int | np.random.Generator | None) -> np.random.Generator:
    """A generator from a seed (None, or a whole number ≥ 0), or the generator itself."""
    if isinstance(seed, np.random.Generator):
        return seed
    if seed is not None and (
        isinstance(seed, bool) or not isinstance(seed, numbers.Integral) or seed < 0
    ):
        raise ParameterError(
            f"seed must be a whole number ≥ 0, a numpy Generator or None, got {seed!r}"
        )
    return np.random.default_rng(seed)


def whole(value: object, name: str, low: int = 0) -> int:
    """``value`` as an int of at least ``low``."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise ParameterError(f"{name} must be a whole number, got {value!r}")
    if value < low:
        raise ParameterError(f"{name} must be at least {low}, got {value}")
    return int(value)
