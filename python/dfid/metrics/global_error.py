"""The acceptance standards' global errors (RMS per frame, ASD per line, SRS per frequency),
weighted by the target's level over the band that holds its energy."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from .._lazy import lazy
from .errors import _frame_rms, _frames, _pair
from .shock import default_srs_freqs, srs
from .spectra import _band, _welch_pair

if TYPE_CHECKING:
    from scipy import signal as sps
else:
    sps = lazy("scipy.signal")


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
