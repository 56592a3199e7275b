"""Shock response spectra (maximax, positive, negative, primary, residual)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .. import _core, threads
from .._arrays import as_signal, positive_float
from .._lazy import lazy
from ..exceptions import ParameterError, ShapeError
from .errors import _rows

if TYPE_CHECKING:
    from scipy import signal as sps
else:
    sps = lazy("scipy.signal")


SRS_KINDS = ("maximax", "positive", "negative", "primary", "residual")


def srs(
    x: object, fs: float, freqs: object, *, q: float = 10.0, kind: str = "maximax"
) -> np.ndarray:
    """Shock response spectrum: the peak absolute acceleration of a single-degree-of-freedom
    oscillator at each natural frequency with its base moved by ``x``, by Smallwood's
    ramp-invariant recursive filter (Smallwood, Shock and Vibration Bulletin 51, 1981; the
    filter of ISO 18431-4), in Rust.

    The residual response is the free vibration after the record (the input continued by
    zeros for one damped period of each oscillator, where its residual peak lies).

    Parameters
    ----------
    x : array_like, shape (samples, channels)
        Base acceleration, any unit (the SRS is in the same).
    fs : float
        Hz.
    freqs : array_like, shape (F,)
        Natural frequencies (Hz), each in (0, fs/2); the filter is accurate to 1 % up to
        about fs/10.
    q : float
        Quality factor (> 0.5); 10 (5 % damping) is the shock-test convention.
    kind : {"maximax", "positive", "negative", "primary", "residual"}
        ``maximax``: the largest absolute peak; ``positive`` / ``negative``: the largest
        positive / negative peak (as a magnitude) over primary and residual;
        ``primary``: the largest absolute peak while the input lasts; ``residual``: after.

    Returns
    -------
    ndarray, shape (F, channels)
    """
    u = as_signal(x, "signal")
    fs = positive_float(fs, "fs")
    try:
        given = np.asarray(freqs)
        if given.dtype.kind == "c":
            raise TypeError("complex")
        f = np.ascontiguousarray(np.atleast_1d(given.astype(np.float64)))
    except (TypeError, ValueError):
        raise ParameterError(f"freqs must be natural frequencies in Hz, got {freqs!r}") from None
    if f.ndim != 1 or f.size == 0:
        raise ShapeError(f"freqs must be a non-empty 1-D array, got shape {f.shape}")
    if np.all(f > 0) and fs / f.min() > 1e8:
        raise ParameterError(
            f"the residual spectrum steps every oscillator through its first free period: "
            f"{fs / f.min():.3g} samples at {f.min():g} Hz and fs = {fs:g} Hz, past the 1e8 "
            "this allows (is fs in Hz?)"
        )
    if kind not in SRS_KINDS:
        raise ParameterError(f"kind must be one of {', '.join(SRS_KINDS)}, got {kind!r}")
    return _srs_of_rows(_rows(u), fs, f, float(q), kind)


def _srs_of_rows(rows: np.ndarray, fs: float, f: np.ndarray, q: float, kind: str) -> np.ndarray:
    """:func:`srs` of the channels ``rows`` ``(channels, samples)`` (arguments checked)."""
    out = np.empty((f.size, rows.shape[0]))
    peaks = threads.map_channels(lambda c: _core.srs_peaks(rows[c], fs, f, q), rows.shape[0])
    for c, (pp, pn, rp, rn) in enumerate(peaks):
        out[:, c] = {
            "maximax": np.maximum.reduce([pp, -pn, rp, -rn]),
            "positive": np.maximum(pp, rp),
            "negative": -np.minimum(pn, rn),
            "primary": np.maximum(pp, -pn),
            "residual": np.maximum(rp, -rn),
        }[kind]
    return out


def default_srs_freqs(fs: float) -> np.ndarray:
    """1/6-octave natural frequencies from ``fs / 500`` to ``fs / 10`` (Hz): where the
    recursion is accurate to 1 % at the record's rate.

    Parameters
    ----------
    fs : float
        Hz.

    Returns
    -------
    ndarray, shape (34,)
    """
    fs = positive_float(fs, "fs")
    n = int(np.floor(6 * np.log2(50.0))) + 1
    return fs / 500 * 2.0 ** (np.arange(n) / 6)
