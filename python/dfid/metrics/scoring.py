"""How a replication scores each run against its target: the per-run summary, the target's
precomputed metrics, and the stop criteria."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from .._arrays import as_signal, positive_float
from .._lazy import lazy
from ..exceptions import ParameterError, ShapeError
from .errors import _frame_rms, _frames, _rows
from .fatigue import _damage_of_rows
from .global_error import _global
from .shock import _srs_of_rows, default_srs_freqs
from .spectra import _asd_error, _band, _spectral_nee, default_nperseg, welch

if TYPE_CHECKING:
    from scipy import signal as sps
else:
    sps = lazy("scipy.signal")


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
