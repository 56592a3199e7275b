"""Errors in the frequency domain: Welch's PSD as dfid takes it, the spectral NEE, and the ASD
error per line against a tolerance band."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from .. import _core, threads
from .._arrays import as_signal, positive_float
from .._lazy import lazy
from ..exceptions import ShapeError

if TYPE_CHECKING:
    from scipy import signal as sps
else:
    sps = lazy("scipy.signal")


def default_nperseg(fs: float) -> int:
    """Welch segment giving ~10 Hz lines: ``fs / 10`` rounded to a power of two (≥ 16).

    Parameters
    ----------
    fs : float
        Hz.
    """
    return 1 << max(4, int(round(np.log2(fs / 10))))


def welch(x: np.ndarray, fs: float, nperseg: int) -> tuple[np.ndarray, np.ndarray]:
    """Welch PSD per channel: Hann window, 50 % overlap, each segment's mean removed,
    one-sided density (what ``scipy.signal.welch(x, fs, nperseg=nperseg, axis=0)`` gives),
    the periodograms summed in Rust, the channels split over the cores.

    Parameters
    ----------
    x : ndarray, shape (samples, channels)
    fs : float
        Hz.
    nperseg : int
        At most the record length.

    Returns
    -------
    freqs : ndarray, shape (nperseg // 2 + 1,)
    psd : ndarray, shape (nperseg // 2 + 1, channels)
        Unit² per Hz.
    """
    x = np.ascontiguousarray(x, dtype=np.float64)
    step = nperseg - nperseg // 2
    count = (x.shape[0] - nperseg) // step + 1
    window = sps.get_window("hann", nperseg)
    scale = 1.0 / (fs * np.sum(window**2))
    c = x.shape[1]
    edges = np.linspace(0, c, min(threads.cores(), c) + 1).astype(int)
    parts = threads.map_channels(
        lambda g: _core.welch_power(x, window, step, int(edges[g]), int(edges[g + 1])),
        len(edges) - 1,
    )
    psd = np.concatenate(parts).T * (scale / count)
    if nperseg % 2:
        psd[1:] *= 2
    else:
        psd[1:-1] *= 2
    return np.fft.rfftfreq(nperseg, 1.0 / fs), psd


def _welch_pair(response: object, target: object, fs: float, nperseg: int | None):
    """Frequencies and the Welch PSDs of response and target, checked to match."""
    y = as_signal(response, "response")
    d = as_signal(target, "target", y.shape[1])
    if y.shape[0] != d.shape[0]:
        raise ShapeError(f"response has {y.shape[0]} samples but target has {d.shape[0]}")
    fs = positive_float(fs, "fs")
    nperseg = min(int(default_nperseg(fs) if nperseg is None else nperseg), y.shape[0])
    f, syy = welch(y, fs, nperseg)
    _, sdd = welch(d, fs, nperseg)
    return f, syy, sdd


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
    f, syy, sdd = _welch_pair(response, target, fs, nperseg)
    return _spectral_nee(f, syy, sdd, band)


def _band(f: np.ndarray, band: tuple[float, float] | None) -> np.ndarray:
    keep = np.ones(f.size, bool) if band is None else (f >= band[0]) & (f <= band[1])
    if not keep.any():
        raise ShapeError(f"the band {band} Hz holds no spectral line")
    return keep


def _spectral_nee(
    f: np.ndarray, syy: np.ndarray, sdd: np.ndarray, band: tuple[float, float] | None
) -> np.ndarray:
    keep = _band(f, band)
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


@dataclass(frozen=True)
class AsdError:
    """The response's ASD against the target's, line by line (MIL-STD-810H 525.2 style).

    Attributes
    ----------
    freqs : ndarray, shape (F,)
        Hz, within the band.
    ratio_db : ndarray, shape (F, channels)
        ``10 log10(S_yy / S_dd)``: + where the response has too much power.
    max_db, min_db : ndarray, shape (channels,)
        The worst excess and deficit over the band.
    rms_db : ndarray, shape (channels,)
        RMS over the band of ``ratio_db``.
    """

    freqs: np.ndarray
    ratio_db: np.ndarray
    max_db: np.ndarray
    min_db: np.ndarray
    rms_db: np.ndarray


def asd_error(
    response: object,
    target: object,
    fs: float,
    *,
    band: tuple[float, float] | None = None,
    nperseg: int | None = None,
) -> AsdError:
    """Line-by-line ratio of the response's auto-spectral density to the target's.

    Parameters
    ----------
    response, target : array_like, shape (samples, channels)
    fs : float
        Hz.
    band : (float, float), optional
        Hz. Within it (or everywhere by default), lines where the target's PSD is more than
        60 dB below its peak are left out: there the ratio measures noise, not replication.
    nperseg : int, optional
        Welch segment (default ``fs / 10`` rounded to a power of two).

    Returns
    -------
    AsdError
    """
    f, syy, sdd = _welch_pair(response, target, fs, nperseg)
    return _asd_error(f, syy, sdd, band)


def _asd_error(
    f: np.ndarray, syy: np.ndarray, sdd: np.ndarray, band: tuple[float, float] | None
) -> AsdError:
    keep = np.ones(f.size, bool) if band is None else (f >= band[0]) & (f <= band[1])
    keep &= np.all(sdd > 1e-6 * sdd.max(axis=0), axis=1)
    if not keep.any():
        raise ShapeError(f"the band {band} Hz holds no line where the target has power")
    with np.errstate(divide="ignore"):
        ratio = 10 * np.log10(syy[keep] / sdd[keep])
    return AsdError(
        freqs=f[keep],
        ratio_db=ratio,
        max_db=ratio.max(axis=0),
        min_db=ratio.min(axis=0),
        rms_db=np.sqrt(np.mean(ratio**2, axis=0)),
    )
