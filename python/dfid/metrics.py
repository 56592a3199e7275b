"""How close a response is to its target."""

from __future__ import annotations

import numpy as np
from scipy import signal as sps

from ._arrays import as_signal, positive_float
from .exceptions import ShapeError

__all__ = ["max_abs_error", "nee", "nee_db", "spectral_nee", "spectral_nee_db"]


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
    return np.abs(as_signal(error, "error")).max(axis=0)


def spectral_nee(
    response: object,
    target: object,
    fs: float,
    *,
    band: tuple[float, float] | None = None,
    nperseg: int | None = None,
) -> np.ndarray:
    """Normalized error energy of the amplitude spectrum, per channel (thesis 7.2.3, Table 7.2).

    ``Σ_f (√S_yy(f) - √S_dd(f))² / Σ_f S_dd(f)`` over the band, with Welch PSDs (Hann,
    50 % overlap). It ignores phase, so a delay or a clock drift between response and target
    does not count: the metric the thesis tracked when its DAQ could not be aligned.

    Parameters
    ----------
    response, target : array_like, shape (samples, channels)
    fs : float
        Sample rate (Hz).
    band : (float, float), optional
        Frequencies (Hz) to sum over, inclusive (default all).
    nperseg : int, optional
        Welch segment length (default ``fs / 10`` rounded to a power of two: ~10 Hz lines).

    Returns
    -------
    ndarray, shape (channels,)
        Linear ratios; 1 for a response that is all zero.
    """
    y = as_signal(response, "response")
    d = as_signal(target, "target", y.shape[1])
    if y.shape[0] != d.shape[0]:
        raise ShapeError(f"response has {y.shape[0]} samples but target has {d.shape[0]}")
    fs = positive_float(fs, "fs")
    if nperseg is None:
        nperseg = 1 << max(4, int(round(np.log2(fs / 10))))
    nperseg = min(int(nperseg), y.shape[0])
    f, syy = sps.welch(y, fs, nperseg=nperseg, axis=0)
    _, sdd = sps.welch(d, fs, nperseg=nperseg, axis=0)
    keep = np.ones(f.size, bool) if band is None else (f >= band[0]) & (f <= band[1])
    if not keep.any():
        raise ShapeError(f"the band {band} Hz holds no spectral line")
    num = np.sum((np.sqrt(syy[keep]) - np.sqrt(sdd[keep])) ** 2, axis=0)
    den = np.sum(sdd[keep], axis=0)
    with np.errstate(divide="ignore", invalid="ignore"):
        out = num / den
    out[den == 0] = np.where(num[den == 0] == 0, 0.0, np.inf)
    return out


def spectral_nee_db(
    response: object,
    target: object,
    fs: float,
    *,
    band: tuple[float, float] | None = None,
    nperseg: int | None = None,
) -> np.ndarray:
    """:func:`spectral_nee` in dB.

    Parameters
    ----------
    response, target : array_like, shape (samples, channels)
    fs : float
    band : (float, float), optional
    nperseg : int, optional

    Returns
    -------
    ndarray, shape (channels,)
    """
    with np.errstate(divide="ignore"):
        return 10.0 * np.log10(spectral_nee(response, target, fs, band=band, nperseg=nperseg))
