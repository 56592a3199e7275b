"""The conventional ILC baselines: time domain with a delayed inverse (thesis 2.4.3) and
frequency domain with a pseudo-inverse of the FRF (2.4.1)."""

from __future__ import annotations

import numpy as np
import scipy.fft

from .._arrays import as_signal, positive_float, unit_interval
from ..exceptions import ParameterError
from ..models import FirModel, Frf

__all__ = ["FreqILC", "TimeILC"]


class TimeILC:
    """Time-domain ILC (eq 2.50): ``u ← u + gain · (Ĝ⁻¹ * e)`` advanced by the inverse's delay.

    Parameters
    ----------
    inverse : FirModel
        A delayed inverse ``(M, N, L)`` from :func:`dfid.inverse.fxlms_inverse` or
        :func:`dfid.inverse.lstsq_inverse`.
    delay : int
        Its delay Δ in samples.
    gain : float
        Iteration constant in (0, 1].
    """

    name = "time ILC"

    def __init__(self, inverse: FirModel, delay: int, *, gain: float = 0.2) -> None:
        if not isinstance(inverse, FirModel):
            raise ParameterError("inverse must be a dfid.FirModel")
        self.inverse = inverse
        self.delay = int(delay)
        if self.delay < 0:
            raise ParameterError(f"delay must be ≥ 0, got {delay}")
        self.gain = unit_interval(gain, "gain")
        self.history: list[dict] = []

    def start(self, target: np.ndarray, fs: float, mask: np.ndarray | None = None) -> None:
        """Check the target against the inverse.

        Parameters
        ----------
        target : ndarray, shape (samples, n_outputs)
        fs : float
        mask : ndarray of bool, shape (samples,), optional
        """
        as_signal(target, "target", self.inverse.n_inputs)
        self.history = []

    def update(self, drive: np.ndarray, response: np.ndarray, error: np.ndarray) -> np.ndarray:
        """``drive + gain · (inverse * error)[t + Δ]``.

        Parameters
        ----------
        drive : ndarray, shape (samples, n_inputs)
        response : ndarray, shape (samples, n_outputs)
        error : ndarray, shape (samples, n_outputs)
        """
        k = error.shape[0]
        padded = np.vstack([error, np.zeros((self.delay, error.shape[1]))])
        correction = self.inverse.simulate(padded)[self.delay : self.delay + k]
        self.history.append({"gain": self.gain})
        return drive + self.gain * correction

    def relax(self, factor: float) -> None:
        """Scale the gain.

        Parameters
        ----------
        factor : float
        """
        self.gain *= positive_float(factor, "factor")


class FreqILC:
    """Frequency-domain ILC (eqs 2.39-2.42): ``U ← U + gain · Ĝ⁺ E`` on the record's DFT lines.

    ``Ĝ⁺`` is the SVD pseudo-inverse per line (eqs 2.31-2.33), dropping singular values
    below ``rcond`` times the largest; lines where any output's coherence is below
    ``coherence_min`` get no correction (the usual practice, 2.2.2.1). An FRF estimate is
    interpolated onto the record's lines; an FIR model is evaluated there exactly.

    Parameters
    ----------
    frf : Frf or FirModel
    gain : float
        Iteration constant μ in (0, 1]; the thesis uses 0.03 after a full first step.
    coherence_min : float
        Lines where an output's coherence is below this get no correction.
    rcond : float
        Singular values below this fraction of the largest are dropped.
    first_gain : float, optional
        Gain of the first update (a full inverse step, as the thesis's initial estimate).
    """

    name = "frequency ILC"

    def __init__(
        self,
        frf: Frf | FirModel,
        *,
        gain: float = 0.5,
        coherence_min: float = 0.75,
        rcond: float = 1e-3,
        first_gain: float | None = None,
    ) -> None:
        if not isinstance(frf, (Frf, FirModel)):
            raise ParameterError("frf must be a dfid.Frf or a dfid.FirModel")
        self.frf = frf
        self.gain = unit_interval(gain, "gain")
        self.coherence_min = float(coherence_min)
        self.rcond = positive_float(rcond, "rcond")
        self.first_gain = None if first_gain is None else unit_interval(first_gain, "first_gain")
        self.history: list[dict] = []

    def start(self, target: np.ndarray, fs: float, mask: np.ndarray | None = None) -> None:
        """Build the pseudo-inverse on the record's DFT lines.

        Parameters
        ----------
        target : ndarray, shape (samples, n_outputs)
        fs : float
        mask : ndarray of bool, shape (samples,), optional
        """
        d = as_signal(target, "target")
        self.samples = d.shape[0]
        freqs = np.fft.rfftfreq(self.samples, 1.0 / fs)
        if isinstance(self.frf, FirModel):
            H = self.frf.frf(freqs)
            ok = np.ones(freqs.size, bool)
        else:
            H = np.empty((freqs.size, *self.frf.H.shape[1:]), complex)
            for i in range(H.shape[1]):
                for j in range(H.shape[2]):
                    src = self.frf.H[:, i, j]
                    H[:, i, j] = np.interp(freqs, self.frf.freqs, src.real) + 1j * np.interp(
                        freqs, self.frf.freqs, src.imag
                    )
            coh = np.stack(
                [np.interp(freqs, self.frf.freqs, c) for c in self.frf.coherence.T], axis=1
            )
            ok = (coh >= self.coherence_min).all(axis=1) & (freqs <= self.frf.freqs[-1])
        if H.shape[1] != d.shape[1]:
            raise ParameterError(
                f"the FRF has {H.shape[1]} outputs but the target has {d.shape[1]}"
            )
        U, s, Vh = np.linalg.svd(H, full_matrices=False)
        keep = s > self.rcond * s[:, :1]
        inv_s = np.where(keep, 1.0 / np.where(keep, s, 1.0), 0.0)
        self.pinv = np.einsum("fmk,fk,fnk->fmn", Vh.conj().transpose(0, 2, 1), inv_s, U.conj())
        self.pinv[~ok] = 0.0
        self.band = ok
        self.history = []

    def update(self, drive: np.ndarray, response: np.ndarray, error: np.ndarray) -> np.ndarray:
        """``drive + gain · IDFT(Ĝ⁺ DFT(error))``.

        Parameters
        ----------
        drive : ndarray, shape (samples, n_inputs)
        response : ndarray, shape (samples, n_outputs)
        error : ndarray, shape (samples, n_outputs)
        """
        gain = self.first_gain if (self.first_gain and not self.history) else self.gain
        E = scipy.fft.rfft(error, axis=0)
        correction = scipy.fft.irfft(np.einsum("fmn,fn->fm", self.pinv, E), n=self.samples, axis=0)
        self.history.append({"gain": gain, "band_lines": int(self.band.sum())})
        return drive + gain * correction

    def relax(self, factor: float) -> None:
        """Scale the gain.

        Parameters
        ----------
        factor : float
        """
        self.gain *= positive_float(factor, "factor")
        if self.first_gain:
            self.first_gain *= factor
