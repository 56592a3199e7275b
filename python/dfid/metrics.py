"""How close a response is to its target."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import scipy.fft
from scipy import signal as sps

from . import _core, threads
from ._arrays import as_signal, positive_float
from .exceptions import ParameterError, ShapeError

__all__ = [
    "AsdError",
    "Criterion",
    "asd_error",
    "default_nperseg",
    "max_abs_error",
    "nee",
    "nee_db",
    "pseudo_damage",
    "pseudo_damage_ratio",
    "rainflow",
    "rms_error",
    "rms_ratio_db",
    "spectral_nee",
    "spectral_nee_db",
    "summary",
    "TargetMetrics",
    "welch",
]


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
    with the segments transformed in batches rather than one by one.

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
    x = np.asarray(x, dtype=np.float64)
    step = nperseg - nperseg // 2
    count = (x.shape[0] - nperseg) // step + 1
    window = sps.get_window("hann", nperseg)
    scale = 1.0 / (fs * np.sum(window**2))
    segments = np.lib.stride_tricks.sliding_window_view(x, nperseg, axis=0)[::step]
    total = np.zeros((nperseg // 2 + 1, x.shape[1]))
    group = max(1, (16 << 20) // (8 * nperseg * x.shape[1]))
    for first in range(0, count, group):
        seg = segments[first : first + group]  # (group, channels, nperseg)
        seg = (seg - seg.mean(axis=2, keepdims=True)) * window
        spec = scipy.fft.rfft(seg, axis=2, workers=threads.fft_workers())
        total += np.sum(spec.real**2 + spec.imag**2, axis=0).T
    psd = total * scale / count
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
    """Global RMS error (MIL-STD-810H 525.2): ``20 log10(RMS response / RMS target)`` per
    channel; 0 dB is a match of overall level whatever the waveform.

    Parameters
    ----------
    response, target : array_like, shape (samples, channels)

    Returns
    -------
    ndarray, shape (channels,)
    """
    y = as_signal(response, "response")
    d = as_signal(target, "target", y.shape[1])
    with np.errstate(divide="ignore"):
        return 20 * np.log10(np.sqrt(np.mean(y**2, axis=0)) / np.sqrt(np.mean(d**2, axis=0)))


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


def rainflow(signal: object) -> tuple[np.ndarray, np.ndarray]:
    """Rainflow cycle counting of one channel, ASTM E1049-85 section 5.4.4 (in Rust).

    Parameters
    ----------
    signal : array_like, shape (samples,) or (samples, 1)

    Returns
    -------
    ranges : ndarray, shape (n,)
        Cycle ranges, in the signal's unit.
    counts : ndarray, shape (n,)
        1.0 for a full cycle, 0.5 for a half cycle (the residue is counted as halves).
    """
    x = as_signal(signal, "signal", 1)
    return _core.rainflow_count(np.ascontiguousarray(x[:, 0]))


def pseudo_damage(signal: object, exponent: float = 5.0) -> np.ndarray:
    """Relative fatigue damage per channel: ``Σ n_i · S_i^m`` over rainflow cycles.

    A Basquin S-N curve ``N = C S^-m`` with Miner's rule makes damage proportional to this
    sum; the unknown constant ``C`` cancels in :func:`pseudo_damage_ratio`.

    Parameters
    ----------
    signal : array_like, shape (samples, channels)
    exponent : float
        Basquin exponent m (3-5 for welded steel, 5-8 for components; 5 by default).

    Returns
    -------
    ndarray, shape (channels,)
    """
    x = as_signal(signal, "signal")
    m = positive_float(exponent, "exponent")
    return np.array(
        [_core.rainflow_damage(np.ascontiguousarray(x[:, c]), m) for c in range(x.shape[1])]
    )


def pseudo_damage_ratio(response: object, target: object, exponent: float = 5.0) -> np.ndarray:
    """Pseudo-damage of the response over that of the target, per channel (1 is a match).

    Parameters
    ----------
    response, target : array_like, shape (samples, channels)
    exponent : float
        Basquin exponent.

    Returns
    -------
    ndarray, shape (channels,)
    """
    y = as_signal(response, "response")
    d = as_signal(target, "target", y.shape[1])
    with np.errstate(divide="ignore", invalid="ignore"):
        return pseudo_damage(y, exponent) / pseudo_damage(d, exponent)


def summary(
    response: object,
    target: object,
    fs: float,
    *,
    band: tuple[float, float] | None = None,
    exponent: float = 5.0,
) -> dict[str, np.ndarray]:
    """Every per-channel metric of a response against its target, by name.

    Parameters
    ----------
    response, target : array_like, shape (samples, channels)
    fs : float
        Hz.
    band : (float, float), optional
        For the spectral metrics (Hz).
    exponent : float
        Basquin exponent of the pseudo-damage.

    Returns
    -------
    dict of str to ndarray, shape (channels,)
        ``nee_db``, ``spectral_nee_db``, ``rms_error``, ``peak_error``, ``rms_ratio_db``,
        ``asd_max_db``, ``asd_min_db``, ``pseudo_damage_ratio``.
    """
    return TargetMetrics(target, fs, band=band, exponent=exponent).summary(response)


class TargetMetrics:
    """The costly target side of :func:`summary`'s metrics, computed once: the target's
    Welch PSD and rainflow pseudo-damage. A campaign scores each run against it, so a
    run's metrics cost only the response's side.

    Parameters
    ----------
    target : array_like, shape (samples, channels)
    fs : float
        Hz.
    band : (float, float), optional
        For the spectral metrics (Hz).
    exponent : float
        Basquin exponent of the pseudo-damage.
    """

    def __init__(
        self,
        target: object,
        fs: float,
        *,
        band: tuple[float, float] | None = None,
        exponent: float = 5.0,
    ) -> None:
        self.target_given = target
        self.target = as_signal(target, "target")
        self.fs = positive_float(fs, "fs")
        self.band = band
        self.exponent = positive_float(exponent, "exponent")
        d = self.target
        self.nperseg = min(default_nperseg(self.fs), d.shape[0])
        self.freqs, self.psd = welch(d, self.fs, self.nperseg)
        _band(self.freqs, band)
        self.damage = pseudo_damage(d, self.exponent)
        self.energy = np.einsum("kc,kc->c", d, d)

    def summary(self, response: object) -> dict[str, np.ndarray]:
        """:func:`summary` of ``response`` against this target.

        Parameters
        ----------
        response : array_like, shape (samples, channels)
        """
        d = self.target
        y = as_signal(response, "response", d.shape[1])
        if y.shape[0] != d.shape[0]:
            raise ShapeError(f"response has {y.shape[0]} samples but target has {d.shape[0]}")
        e = d - y
        _, syy = welch(y, self.fs, self.nperseg)
        asd = _asd_error(self.freqs, syy, self.psd, self.band)
        # One pass each for the error's and the response's energy (same sums as nee_db,
        # rms_error and rms_ratio_db).
        err = np.einsum("kc,kc->c", e, e)
        out = np.einsum("kc,kc->c", y, y)
        with np.errstate(divide="ignore", invalid="ignore"):
            spectral = 10 * np.log10(_spectral_nee(self.freqs, syy, self.psd, self.band))
            damage = pseudo_damage(y, self.exponent) / self.damage
            nee_ratio = err / self.energy
            nee_ratio[self.energy == 0] = np.where(err[self.energy == 0] == 0, 0.0, np.inf)
            level = 10 * np.log10(out / self.energy)
            nee_level = 10 * np.log10(nee_ratio)
        return {
            "nee_db": nee_level,
            "spectral_nee_db": spectral,
            "rms_error": np.sqrt(err / d.shape[0]),
            "peak_error": np.maximum(e.max(axis=0), -e.min(axis=0)),
            "rms_ratio_db": level,
            "asd_max_db": asd.max_db,
            "asd_min_db": asd.min_db,
            "pseudo_damage_ratio": damage,
        }


@dataclass(frozen=True)
class Criterion:
    """A stop criterion over :func:`summary`'s metrics, for :func:`dfid.replicate`'s ``stop``.

    Met when every channel satisfies every bound given.

    Parameters
    ----------
    nee_db : float, optional
        NEE at or below this (dB).
    spectral_nee_db : float, optional
    rms_ratio_db : float, optional
        ``|global RMS error|`` at most this (dB).
    asd_db : float, optional
        Every ASD line within ± this (dB) of the target's.
    pseudo_damage : float, optional
        Pseudo-damage ratio within ``1 ± pseudo_damage`` (0.1: ±10 %).
    exponent : float
        Basquin exponent of the pseudo-damage.
    band : (float, float), optional
        For the spectral metrics (Hz).
    """

    nee_db: float | None = None
    spectral_nee_db: float | None = None
    rms_ratio_db: float | None = None
    asd_db: float | None = None
    pseudo_damage: float | None = None
    exponent: float = 5.0
    band: tuple[float, float] | None = None

    def values(self, response: object, target: object, fs: float) -> Mapping[str, np.ndarray]:
        """:func:`summary` with this criterion's band and exponent.

        Parameters
        ----------
        response, target : array_like, shape (samples, channels)
        fs : float
        """
        cached = self.__dict__.get("_reference")
        if cached is None or cached.target_given is not target or cached.fs != fs:
            cached = TargetMetrics(target, fs, band=self.band, exponent=self.exponent)
            cached.target_given = target
            object.__setattr__(self, "_reference", cached)  # a cache, not state: frozen
        return cached.summary(response)

    def met(self, response: object, target: object, fs: float) -> bool:
        """Whether every bound holds on every channel.

        Parameters
        ----------
        response, target : array_like, shape (samples, channels)
        fs : float
        """
        v = self.values(response, target, fs)
        checks = []
        if self.nee_db is not None:
            checks.append(v["nee_db"] <= self.nee_db)
        if self.spectral_nee_db is not None:
            checks.append(v["spectral_nee_db"] <= self.spectral_nee_db)
        if self.rms_ratio_db is not None:
            checks.append(np.abs(v["rms_ratio_db"]) <= self.rms_ratio_db)
        if self.asd_db is not None:
            checks.append((v["asd_max_db"] <= self.asd_db) & (v["asd_min_db"] >= -self.asd_db))
        if self.pseudo_damage is not None:
            checks.append(np.abs(v["pseudo_damage_ratio"] - 1) <= self.pseudo_damage)
        if not checks:
            raise ParameterError("a Criterion needs at least one bound")
        return bool(np.all(checks))

    def __str__(self) -> str:
        parts = []
        for name in ("nee_db", "spectral_nee_db", "rms_ratio_db", "asd_db", "pseudo_damage"):
            value = getattr(self, name)
            if value is not None:
                parts.append(f"{name} {value:g}")
        return ", ".join(parts)
