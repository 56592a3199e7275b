"""The conventional ILC baselines: time domain with a delayed inverse (thesis 2.4.3) and
frequency domain with a pseudo-inverse of the FRF (2.4.1)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .._arrays import as_signal, positive_float, unit_interval, whole
from .._lazy import lazy
from ..exceptions import ParameterError
from ..inverse import RULES, record_inverse
from ..models import FirModel, Frf
from .base import checked_model

if TYPE_CHECKING:
    import scipy.fft
else:
    scipy = lazy("scipy")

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
        self.delay = whole(delay, "delay")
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

    ``Ĝ⁺`` is a regularized pseudo-inverse per line (:func:`dfid.inverse.line_inverse`):
    the thesis's truncated SVD (eqs 2.31-2.33, singular values below ``rcond`` times the
    largest dropped), or Tikhonov with λ given or chosen on the target by generalized
    cross-validation or the L-curve. Lines outside ``band``, and lines where an estimate's
    coherence is below ``coherence_min`` (the usual practice, 2.2.2.1), get no correction.
    The inverse is taken in output space weighted by ``output_weights``, so that outputs in
    different units count alike. An FRF estimate is interpolated onto the record's lines;
    an FIR model is evaluated there exactly.

    Parameters
    ----------
    frf : Frf or FirModel
    gain : float
        Iteration constant μ in (0, 1]; the thesis uses 0.03 after a full first step.
    coherence_min : float
        Lines where an output's coherence is below this get no correction.
    rule : {"gcv", "truncate", "tikhonov", "lcurve"}
        How the inverse is regularized (``regularization`` of
        :func:`dfid.inverse.line_inverse`). GCV (the default) chooses a Tikhonov λ on the
        target: on the quarter car (an FIR model, a road load) its first step reaches
        -17.3 dB where the thesis's truncation (``"truncate"``, ``rcond``) reaches -8.6, and
        on the SISO benches it ends 1-3 dB lower.
    rcond : float
        For ``"truncate"``: singular values below this fraction of the largest are dropped.
    ridge : float, optional
        For ``"tikhonov"``: λ relative to λmax(ĜᴴĜ), the square of the largest singular
        value, as :class:`NewtonILC`'s ``ridge`` (the inverse's ``lam`` is its square root).
    band : (float, float), optional
        Hz: only these lines are corrected.
    output_weights : {"target", None} or array_like, shape (N,)
        See :func:`dfid.scaling.output_weights`.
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
        rule: str = "gcv",
        rcond: float = 1e-3,
        ridge: float | None = None,
        band: tuple[float, float] | None = None,
        output_weights: str | np.ndarray | None = "target",
        first_gain: float | None = None,
    ) -> None:
        if isinstance(frf, FirModel):
            checked_model(frf)
        elif not isinstance(frf, Frf) or not np.any(frf.H):
            raise ParameterError("frf must be a dfid.Frf or a dfid.FirModel, not all zeros")
        if rule not in RULES:
            raise ParameterError(f"rule must be one of {', '.join(RULES)}, got {rule!r}")
        if rule == "tikhonov" and ridge is None:
            raise ParameterError('rule="tikhonov" needs ridge')
        self.frf = frf
        self.gain = unit_interval(gain, "gain")
        self.coherence_min = positive_float(coherence_min, "coherence_min", allow_zero=True)
        if self.coherence_min > 1:
            raise ParameterError(f"coherence_min is a coherence, in [0, 1], got {coherence_min}")
        self.rule = rule
        self.rcond = positive_float(rcond, "rcond")
        self.ridge = None if ridge is None else positive_float(ridge, "ridge")
        self.band = None if band is None else (float(band[0]), float(band[1]))
        self.output_weights = output_weights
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
        inv, _ = record_inverse(
            self.frf,
            d,
            fs,
            band=self.band,
            rule=self.rule,
            rcond=self.rcond,
            ridge=self.ridge,
            coherence_min=self.coherence_min,
            output_weights=self.output_weights,
        )
        self.pinv = inv.pinv
        self.lines = inv.kept
        self.chosen_ridge = inv.ridge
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
        self.history.append(
            {"gain": gain, "band_lines": int(self.lines.sum()), "ridge": self.chosen_ridge}
        )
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
