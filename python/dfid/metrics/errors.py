"""Errors in the time domain: the normalized error energy (NEE,
thesis eq 2.51), the largest and the RMS error, the RMS ratio,
and TRAC, the time response assurance criterion."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .._arrays import as_signal, positive_float
from .._lazy import lazy
from ..exceptions import ParameterError, ShapeError

if TYPE_CHECKING:
    from scipy import signal as sps
else:
    sps = lazy("scipy.signal")


def _error_target(error: object, target: object) -> tuple[np.ndarray, np.ndarray]:
    e = as_signal(error, "error")
    d = as_signal(target, "target", e.shape[1])
    if e.shape[0] != d.shape[0]:
        raise ShapeError(f"error has {e.shape[0]} samples but target has {d.shape[0]}")
    return e, d


def nee(error: object, target: object) -> np.ndarray:
    """Normalized error energy (thesis eq 2.51) per channel: ``e·e / d·d``.

    Parameters
    ----------
    error : array_like, shape (samples, channels)
        Target minus response.
    target : array_like, shape (samples, channels)

    Returns
    -------
    ndarray, shape (channels,)
        Linear ratios; a channel whose target is all zero gives 0 if its error is zero too,
        else infinity.
    """
    e, d = _error_target(error, target)
    num = np.einsum("kc,kc->c", e, e)
    den = np.einsum("kc,kc->c", d, d)
    with np.errstate(divide="ignore", invalid="ignore"):
        out = num / den
    out[den == 0] = np.where(num[den == 0] == 0, 0.0, np.inf)
    return out


def nee_db(error: object, target: object) -> np.ndarray:
    """:func:`nee` in dB (``10 log10``): -50 means the error energy is 10⁻⁵ of the target's.

    Parameters
    ----------
    error : array_like, shape (samples, channels)
        Target minus response.
    target : array_like, shape (samples, channels)

    Returns
    -------
    ndarray, shape (channels,)
    """
    with np.errstate(divide="ignore"):
        return 10.0 * np.log10(nee(error, target))


def max_abs_error(error: object) -> np.ndarray:
    """Largest absolute error per channel, in the channel's unit.

    Parameters
    ----------
    error : array_like, shape (samples, channels)

    Returns
    -------
    ndarray, shape (channels,)
    """
    e = as_signal(error, "error")
    return np.maximum(e.max(axis=0), -e.min(axis=0))  # no |e| temporary of the record's size


def rms_error(error: object) -> np.ndarray:
    """RMS of the error per channel, in the channel's unit.

    Parameters
    ----------
    error : array_like, shape (samples, channels)

    Returns
    -------
    ndarray, shape (channels,)
    """
    e = as_signal(error, "error")
    return np.sqrt(np.mean(e**2, axis=0))


def rms_ratio_db(response: object, target: object) -> np.ndarray:
    """RMS level error per channel over the whole record: ``20 log10(RMS response / RMS
    target)``; 0 dB is a match of overall level whatever the waveform. (The standard's
    *global* RMS error is frame by frame and across channels: :func:`global_rms_error`.)

    Parameters
    ----------
    response, target : array_like, shape (samples, channels)

    Returns
    -------
    ndarray, shape (channels,)
    """
    y, d = _pair(response, target)
    with np.errstate(divide="ignore"):
        return 20 * np.log10(np.sqrt(np.mean(y**2, axis=0)) / np.sqrt(np.mean(d**2, axis=0)))


def _frames(k: int, fs: float, frame: float, overlap: float) -> tuple[np.ndarray, int]:
    """Start samples of the frames of ``frame`` s with fractional ``overlap``, and their
    length; one frame of the whole record when it is shorter."""
    fs = positive_float(fs, "fs")
    n = min(k, max(2, int(round(positive_float(frame, "frame") * fs))))
    if not 0 <= overlap < 1:
        raise ParameterError(f"overlap must be in [0, 1), got {overlap}")
    hop = max(1, int(round(n * (1 - overlap))))
    return np.arange(0, k - n + 1, hop), n


def _framed_sums(x: np.ndarray, starts: np.ndarray, n: int, *, squares: bool = False) -> np.ndarray:
    """``Σ x`` (``Σ x²`` with ``squares``) over each frame, ``(frames, channels)``. Frames a
    whole number of hops long (50 % overlap) add up sums over hops, each a contiguous
    reduction of the record in place; others come from one cumulative sum (a strided scan,
    several times slower on a long record)."""
    hop = int(starts[1] - starts[0]) if starts.size > 1 else n
    if starts[0] == 0 and n % hop == 0:
        hops = x[: (starts.size - 1) * hop + n].reshape(-1, hop, x.shape[1])
        blocks = np.einsum("bhc,bhc->bc", hops, hops) if squares else hops.sum(axis=1)
        c = np.zeros((blocks.shape[0] + 1, x.shape[1]))
        np.cumsum(blocks, axis=0, out=c[1:])
        first = np.arange(starts.size)
        return c[first + n // hop] - c[first]
    c = np.zeros((x.shape[0] + 1, x.shape[1]))
    np.cumsum(x * x if squares else x, axis=0, out=c[1:])
    return c[starts + n] - c[starts]


def _frame_rms(x: np.ndarray, starts: np.ndarray, n: int) -> np.ndarray:
    """RMS of each frame, ``(frames, channels)``."""
    return np.sqrt(_framed_sums(x, starts, n, squares=True) / n)


def trac(
    response: object,
    target: object,
    *,
    fs: float | None = None,
    frame: float | None = None,
    overlap: float = 0.5,
) -> np.ndarray:
    """Time response assurance criterion per channel: ``(Σ d·y)² / (Σ d² · Σ y²)``, 1 for a
    response proportional to the target, 0 for one orthogonal to it. It scores the
    waveform's shape, not its level (pair it with :func:`rms_ratio_db`).

    Parameters
    ----------
    response, target : array_like, shape (samples, channels)
    fs : float, optional
        Hz; needed with ``frame``.
    frame : float, optional
        Frame length (s): TRAC frame by frame instead of over the whole record.
    overlap : float
        Of consecutive frames, in [0, 1).

    Returns
    -------
    ndarray, shape (channels,), or (frames, channels) with ``frame``
        0 where the response is all zero, NaN where the target is.
    """
    y, d = _pair(response, target)
    if frame is None:
        dy, dd, yy = (np.einsum("kc,kc->c", a, b) for a, b in ((d, y), (d, d), (y, y)))
    else:
        if fs is None:
            raise ParameterError("trac with a frame needs fs")
        starts, n = _frames(d.shape[0], fs, frame, overlap)
        dy, dd, yy = (_framed_sums(a * b, starts, n) for a, b in ((d, y), (d, d), (y, y)))
    with np.errstate(divide="ignore", invalid="ignore"):
        # A silent response has none of the target's shape: 0, not an undefined 0 / 0.
        return np.where(dd > 0, np.where(yy > 0, dy**2 / (dd * yy), 0.0), np.nan)


def _pair(response: object, target: object) -> tuple[np.ndarray, np.ndarray]:
    y = as_signal(response, "response")
    d = as_signal(target, "target", y.shape[1])
    if y.shape[0] != d.shape[0]:
        raise ShapeError(f"response has {y.shape[0]} samples but target has {d.shape[0]}")
    return y, d


def _rows(x: np.ndarray) -> np.ndarray:
    """``x`` ``(samples, channels)`` as contiguous rows ``(channels, samples)``, copied a
    cache's worth of samples at a time: one pass over the record, where a copy per column
    reads all of it once per channel."""
    if x.shape[1] == 1 or x.flags.f_contiguous:
        return np.ascontiguousarray(x.T)
    rows = np.empty((x.shape[1], x.shape[0]))
    block = max(1, (1 << 19) // x.shape[1])
    for s in range(0, x.shape[0], block):
        rows[:, s : s + block] = x[s : s + block].T
    return rows
