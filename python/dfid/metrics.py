"""How close a response is to its target."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from . import _core, threads
from ._arrays import as_signal, positive_float
from ._lazy import lazy
from .exceptions import ParameterError, ShapeError

if TYPE_CHECKING:
    from scipy import signal as sps
else:
    sps = lazy("scipy.signal")

__all__ = [
    "AsdError",
    "Criterion",
    "GlobalError",
    "SRS_KINDS",
    "asd_error",
    "default_nperseg",
    "default_srs_freqs",
    "global_asd_error",
    "global_rms_error",
    "global_srs_error",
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
    "srs",
    "summary",
    "TargetMetrics",
    "trac",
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


#: The share of the target's squared level the frames (or lines) a global error is judged
#: on hold: the quietest frames and emptiest lines that hold the last 0.1 % are left out, so
#: a frame at rest (a ratio of two noise levels) cannot decide it.
HELD = 0.999


@dataclass(frozen=True)
class GlobalError:
    """A global error (MIL-STD-810H Method 527.2 Annex C): one dB value per frame or line,
    each channel's dB error weighted by its share of the target's squared level there.

    Attributes
    ----------
    at : ndarray, shape (n,)
        Frame centres (s) or frequencies (Hz).
    db : ndarray, shape (n,)
        ``Σ_c w_c E_c`` with ``w_c = L_c² / Σ_j L_j²`` (``L`` the target's level: frame RMS,
        ASD or SRS) and ``E_c`` the channel's dB error (``20 log10`` of an amplitude ratio,
        ``10 log10`` of a PSD ratio). NaN where the target is silent on every channel.
    weight : ndarray, shape (n,), optional
        The target's squared level in each frame or line, summed over the channels (None:
        all alike).
    """

    at: np.ndarray
    db: np.ndarray
    weight: np.ndarray | None = None

    @property
    def held(self) -> np.ndarray:
        """Which frames or lines are judged, ``(n,)`` bool: the fewest, loudest ones that
        hold :data:`HELD` of the target's squared level."""
        if self.weight is None:
            return np.isfinite(self.db)
        w = np.where(np.isfinite(self.db), np.asarray(self.weight, dtype=float), 0.0)
        total = w.sum()
        if not total > 0:
            return np.zeros(w.shape, bool)
        order = np.argsort(-w, kind="stable")
        count = int(np.searchsorted(np.cumsum(w[order]) / total, HELD)) + 1
        out = np.zeros(w.shape, bool)
        out[order[:count]] = True
        return out & (w > 0)

    @property
    def span(self) -> tuple[float, float] | None:
        """The first and last ``at`` judged (s or Hz), for a report to state."""
        held = self.held
        return (float(self.at[held].min()), float(self.at[held].max())) if held.any() else None

    @property
    def worst(self) -> float:
        """The largest ``|db|`` over the frames or lines judged (:attr:`held`), in dB: what a
        tolerance of ± dB is checked against."""
        judged = self.db[self.held]
        return float(np.max(np.abs(judged))) if judged.size else float("nan")


def _weighted_db(level_y: np.ndarray, level_d: np.ndarray, power: bool) -> np.ndarray:
    """``Σ_c w_c E_c`` row by row (see :class:`GlobalError`)."""
    w_num = level_d**2
    total = w_num.sum(axis=1, keepdims=True)
    with np.errstate(divide="ignore", invalid="ignore"):
        w = w_num / total
        e = (10.0 if power else 20.0) * np.log10(level_y / level_d)
        terms = np.where(w > 0, w * e, 0.0)
        return np.where(total[:, 0] > 0, terms.sum(axis=1), np.nan)


def _global(at: np.ndarray, level_y: np.ndarray, level_d: np.ndarray, power: bool) -> GlobalError:
    """:class:`GlobalError` of levels ``(n, channels)``, weighted by the target's squared
    level (a PSD is one already)."""
    weight = (level_d if power else level_d**2).sum(axis=1)
    return GlobalError(at, _weighted_db(level_y, level_d, power), weight)


def global_rms_error(
    response: object, target: object, fs: float, *, frame: float = 1.0, overlap: float = 0.5
) -> GlobalError:
    """Global RMS error frame by frame, as MIL-STD-810H Method 527.2 Annex C defines it
    (followed as ForceFinder's documentation of it spells it out: Sandia's
    ``global_rms_error``): each frame's per-channel ``20 log10(RMS y / RMS d)`` weighted by
    the channel's share of the target's mean square in that frame.

    Parameters
    ----------
    response, target : array_like, shape (samples, channels)
    fs : float
        Hz.
    frame : float
        Frame length (s).
    overlap : float
        Of consecutive frames, in [0, 1).

    Returns
    -------
    GlobalError
        ``at`` the frame centres (s).
    """
    y, d = _pair(response, target)
    starts, n = _frames(d.shape[0], fs, frame, overlap)
    return _global((starts + n / 2) / fs, _frame_rms(y, starts, n), _frame_rms(d, starts, n), False)


def global_asd_error(
    response: object,
    target: object,
    fs: float,
    *,
    band: tuple[float, float] | None = None,
    nperseg: int | None = None,
) -> GlobalError:
    """Global ASD error line by line (MIL-STD-810H Method 527.2 Annex C, as
    :func:`global_rms_error`): each channel's ``10 log10(S_yy / S_dd)`` weighted by
    ``S_dd² / Σ S_dd²`` on that line. Welch PSDs as :func:`asd_error`.

    Parameters
    ----------
    response, target : array_like, shape (samples, channels)
    fs : float
        Hz.
    band : (float, float), optional
        Hz (default every line).
    nperseg : int, optional

    Returns
    -------
    GlobalError
        ``at`` the frequencies (Hz).
    """
    f, syy, sdd = _welch_pair(response, target, fs, nperseg)
    keep = _band(f, band)
    return _global(f[keep], syy[keep], sdd[keep], True)


def global_srs_error(
    response: object,
    target: object,
    fs: float,
    *,
    freqs: object | None = None,
    q: float = 10.0,
) -> GlobalError:
    """Global SRS error per natural frequency (MIL-STD-810H Method 527.2 Annex C, as
    :func:`global_rms_error`): each channel's ``20 log10(SRS y / SRS d)`` (maximax)
    weighted by ``SRS_d² / Σ SRS_d²`` at that frequency.

    Parameters
    ----------
    response, target : array_like, shape (samples, channels)
    fs : float
        Hz.
    freqs : array_like, shape (F,), optional
        Hz (default :func:`default_srs_freqs`).
    q : float

    Returns
    -------
    GlobalError
        ``at`` the frequencies (Hz).
    """
    y, d = _pair(response, target)
    f = default_srs_freqs(fs) if freqs is None else np.asarray(freqs, dtype=np.float64)
    return _global(f, srs(y, fs, f, q=q), srs(d, fs, f, q=q), False)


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
    return _damage_of_rows(_rows(x), positive_float(exponent, "exponent"))


def _damage_of_rows(rows: np.ndarray, m: float) -> np.ndarray:
    """:func:`pseudo_damage` of the channels ``rows`` ``(channels, samples)``."""
    return np.array(threads.map_channels(lambda c: _core.rainflow_damage(rows[c], m), len(rows)))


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
    y, d = _pair(response, target)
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
        ``trac``, ``asd_max_db``, ``asd_min_db``, ``pseudo_damage_ratio``.
    """
    return TargetMetrics(target, fs, band=band, exponent=exponent).summary(response)


_ERROR_BLOCK = 1 << 15  # samples of the error held at once while a run is scored


class TargetMetrics:
    """The costly target side of :func:`summary`'s metrics, computed once: the target's
    Welch PSD, rainflow pseudo-damage, frame RMS and SRS. A campaign scores each run against
    it, so a run's metrics cost only the response's side.

    Parameters
    ----------
    target : array_like, shape (samples, channels)
    fs : float
        Hz.
    band : (float, float), optional
        For the spectral metrics (Hz).
    exponent : float
        Basquin exponent of the pseudo-damage.
    frame : float
        Frame of the global RMS error (s).
    """

    def __init__(
        self,
        target: object,
        fs: float,
        *,
        band: tuple[float, float] | None = None,
        exponent: float = 5.0,
        frame: float = 1.0,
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
        rows = _rows(d)
        self.damage = _damage_of_rows(rows, self.exponent)
        self.energy = np.einsum("kc,kc->c", d, d)
        self.frames = _frames(d.shape[0], self.fs, frame, 0.5)
        self.frame_rms = _frame_rms(d, *self.frames)
        self.srs_freqs = default_srs_freqs(self.fs)
        self.srs = _srs_of_rows(rows, self.fs, self.srs_freqs, 10.0, "maximax")

    def summary(self, response: object) -> dict[str, np.ndarray]:
        """:func:`summary` of ``response`` against this target.

        Parameters
        ----------
        response : array_like, shape (samples, channels)
        """
        y = self._checked(response)
        return self._summary(y, welch(y, self.fs, self.nperseg)[1], _rows(y))

    def acceptance(self, response: object) -> dict[str, float]:
        """The global errors of MIL-STD-810H Method 527.2 Annex C against this target, each
        as its worst ``|dB|`` over the frames or lines that hold 99.9 % of the target
        (:attr:`GlobalError.held`): ``global_rms_db`` (frames of ``frame`` s, 50 % overlap),
        ``global_asd_db`` (the Welch lines, within ``band``) and ``global_srs_db``
        (maximax, Q = 10, :func:`default_srs_freqs`).

        Parameters
        ----------
        response : array_like, shape (samples, channels)
        """
        y = self._checked(response)
        return self._acceptance(y, welch(y, self.fs, self.nperseg)[1], _rows(y))

    def judged(self) -> dict[str, tuple[float, float] | None]:
        """Where :meth:`acceptance`'s global errors are judged: per error, the first and last
        frame centre (s) or line and SRS frequency (Hz) among those that hold :data:`HELD` of
        the target (:attr:`GlobalError.span`; None where the target is silent). They depend
        on the target alone, so every run of it is judged over the same span."""
        keep = _band(self.freqs, self.band)
        centres = (self.frames[0] + self.frames[1] / 2) / self.fs
        return {
            "global_rms_db": _global(centres, self.frame_rms, self.frame_rms, False).span,
            "global_asd_db": _global(self.freqs[keep], self.psd[keep], self.psd[keep], True).span,
            "global_srs_db": _global(self.srs_freqs, self.srs, self.srs, False).span,
        }

    def score(self, response: object) -> tuple[dict[str, np.ndarray], dict[str, float]]:
        """:meth:`summary` and :meth:`acceptance` together, the response's PSD computed once
        (what a campaign records for every run).

        Parameters
        ----------
        response : array_like, shape (samples, channels)
        """
        y = self._checked(response)
        syy, rows = welch(y, self.fs, self.nperseg)[1], _rows(y)
        return self._summary(y, syy, rows), self._acceptance(y, syy, rows)

    def _checked(self, response: object) -> np.ndarray:
        d = self.target
        y = as_signal(response, "response", d.shape[1])
        if y.shape[0] != d.shape[0]:
            raise ShapeError(f"response has {y.shape[0]} samples but target has {d.shape[0]}")
        return y

    def _summary(self, y: np.ndarray, syy: np.ndarray, rows: np.ndarray) -> dict[str, np.ndarray]:
        d = self.target
        asd = _asd_error(self.freqs, syy, self.psd, self.band)
        # The error's energy and extremes block by block: no record-sized error array.
        err, hi, lo = np.zeros(d.shape[1]), d[0] - y[0], d[0] - y[0]
        for s in range(0, d.shape[0], _ERROR_BLOCK):
            e = d[s : s + _ERROR_BLOCK] - y[s : s + _ERROR_BLOCK]
            err += np.einsum("kc,kc->c", e, e)
            np.maximum(hi, e.max(axis=0), out=hi)
            np.minimum(lo, e.min(axis=0), out=lo)
        out = np.einsum("kc,kc->c", y, y)
        with np.errstate(divide="ignore", invalid="ignore"):
            spectral = 10 * np.log10(_spectral_nee(self.freqs, syy, self.psd, self.band))
            damage = _damage_of_rows(rows, self.exponent) / self.damage
            nee_ratio = err / self.energy
            nee_ratio[self.energy == 0] = np.where(err[self.energy == 0] == 0, 0.0, np.inf)
            level = 10 * np.log10(out / self.energy)
            nee_level = 10 * np.log10(nee_ratio)
            dy = np.einsum("kc,kc->c", d, y)
            shape = np.where(
                self.energy > 0, np.where(out > 0, dy**2 / (self.energy * out), 0.0), np.nan
            )
        return {
            "nee_db": nee_level,
            "spectral_nee_db": spectral,
            "rms_error": np.sqrt(err / d.shape[0]),
            "peak_error": np.maximum(hi, -lo),
            "rms_ratio_db": level,
            "trac": shape,
            "asd_max_db": asd.max_db,
            "asd_min_db": asd.min_db,
            "pseudo_damage_ratio": damage,
        }

    def _acceptance(self, y: np.ndarray, syy: np.ndarray, rows: np.ndarray) -> dict[str, float]:
        keep = _band(self.freqs, self.band)
        return {
            "global_rms_db": _global(
                self.frames[0], _frame_rms(y, *self.frames), self.frame_rms, False
            ).worst,
            "global_asd_db": _global(self.freqs[keep], syy[keep], self.psd[keep], True).worst,
            "global_srs_db": _global(
                self.srs_freqs,
                _srs_of_rows(rows, self.fs, self.srs_freqs, 10.0, "maximax"),
                self.srs,
                False,
            ).worst,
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
        ``|RMS level error|`` (:func:`rms_ratio_db`) at most this (dB).
    trac : float, optional
        TRAC at least this on every channel (e.g. 0.9).
    global_rms_db, global_asd_db, global_srs_db : float, optional
        The MIL-STD-810H global errors (:meth:`TargetMetrics.acceptance`) within ± this
        (dB) on every frame, line or SRS frequency.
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
    trac: float | None = None
    global_rms_db: float | None = None
    global_asd_db: float | None = None
    global_srs_db: float | None = None
    asd_db: float | None = None
    pseudo_damage: float | None = None
    exponent: float = 5.0
    band: tuple[float, float] | None = None

    def values(self, response: object, target: object, fs: float) -> Mapping[str, np.ndarray]:
        """:func:`summary` with this criterion's band and exponent, and the global errors
        when a bound asks for them.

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
        out = dict(cached.summary(response))
        if any(getattr(self, k) is not None for k in _GLOBAL_BOUNDS):
            out.update({k: np.array([v]) for k, v in cached.acceptance(response).items()})
        return out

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
        if self.trac is not None:
            checks.append(v["trac"] >= self.trac)
        for key in _GLOBAL_BOUNDS:
            bound = getattr(self, key)
            if bound is not None:
                checks.append(np.asarray(v[key]) <= bound)
        if self.asd_db is not None:
            checks.append((v["asd_max_db"] <= self.asd_db) & (v["asd_min_db"] >= -self.asd_db))
        if self.pseudo_damage is not None:
            checks.append(np.abs(v["pseudo_damage_ratio"] - 1) <= self.pseudo_damage)
        if not checks:
            raise ParameterError("a Criterion needs at least one bound")
        return all(bool(np.all(c)) for c in checks)

    def __str__(self) -> str:
        parts = []
        for name in (
            "nee_db",
            "spectral_nee_db",
            "rms_ratio_db",
            "trac",
            *_GLOBAL_BOUNDS,
            "asd_db",
            "pseudo_damage",
        ):
            value = getattr(self, name)
            if value is not None:
                parts.append(f"{name} {value:g}")
        return ", ".join(parts)


_GLOBAL_BOUNDS = ("global_rms_db", "global_asd_db", "global_srs_db")
