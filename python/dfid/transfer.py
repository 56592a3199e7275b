"""Discrete transfer functions: a least-squares fit to a frequency response (scipy has no
``invfreqz``) and the ZMETC stable inverse (thesis 3.4.2, eqs 3.8-3.10)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.signal

from ._arrays import as_float_array, positive_float, positive_int
from .exceptions import ParameterError, ShapeError
from .ident import FirModel, Frf

__all__ = ["TransferFunction", "fit_tf", "zmetc_inverse"]


@dataclass
class TransferFunction:
    """``G(z) = B(z⁻¹) / A(z⁻¹)`` with ``a[0] = 1``, SISO.

    Attributes
    ----------
    b, a : ndarray
        Coefficients of ascending powers of z⁻¹.
    fs : float
        Hz.
    """

    b: np.ndarray
    a: np.ndarray
    fs: float

    @property
    def zeros(self) -> np.ndarray:
        return np.roots(self.b) if self.b.size > 1 else np.array([])

    @property
    def poles(self) -> np.ndarray:
        return np.roots(self.a) if self.a.size > 1 else np.array([])

    def frf(self, freqs: object) -> np.ndarray:
        """``G(e^{j 2π f / fs})``.

        Parameters
        ----------
        freqs : array_like, shape (F,)
            Hz.

        Returns
        -------
        ndarray, shape (F,), complex
        """
        f = as_float_array(freqs, "freqs", 1)
        return scipy.signal.freqz(self.b, self.a, worN=f, fs=self.fs)[1]

    def impulse(self, length: int) -> np.ndarray:
        """The first ``length`` samples of the impulse response, shape ``(length,)``.

        Parameters
        ----------
        length : int
        """
        x = np.zeros(positive_int(length, "length"))
        x[0] = 1.0
        return scipy.signal.lfilter(self.b, self.a, x)


def fit_tf(
    response: Frf | FirModel,
    zeros: int,
    poles: int,
    *,
    fmax: float | None = None,
    coherence_min: float = 0.0,
    iterations: int = 20,
) -> TransferFunction:
    """Fit ``B(z⁻¹)/A(z⁻¹)`` to a SISO frequency response by Sanathanan-Koerner iterations.

    Each iteration solves the linearised (Levy) least-squares problem ``min Σ |B - H A|² /
    |A_prev|²`` over the fitted lines, so the weighting converges to the true output error.
    Unstable poles are reflected inside the unit circle (same magnitude response).

    Parameters
    ----------
    response : Frf or FirModel
        One input, one output.
    zeros, poles : int
        Orders of B and A (``len(b) = zeros + 1``, ``len(a) = poles + 1``).
    fmax : float, optional
        Fit lines up to this frequency (Hz); default Nyquist.
    coherence_min : float
        With an Frf, fit only lines whose coherence exceeds this.
    iterations : int
        SK iterations (1 is Levy's method).

    Returns
    -------
    TransferFunction
    """
    if isinstance(response, FirModel):
        if response.taps.shape[:2] != (1, 1):
            raise ShapeError("fit_tf fits one path: give a SISO model")
        fs = response.fs
        freqs = np.linspace(0.0, fs / 2, 4097)
        H = response.frf(freqs)[:, 0, 0]
        ok = np.ones(freqs.size, bool)
    elif isinstance(response, Frf):
        if response.H.shape[1:] != (1, 1):
            raise ShapeError("fit_tf fits one path: give a SISO FRF")
        freqs, H = response.freqs, response.H[:, 0, 0]
        fs = 2 * freqs[-1]
        # The DC line of a detrended estimate is meaningless: leave it out.
        ok = (response.coherence[:, 0] > coherence_min) & (freqs > 0)
    else:
        raise ParameterError("response must be a dfid.Frf or a dfid.FirModel")
    nb, na = int(zeros), positive_int(poles, "poles")
    if nb < 0:
        raise ParameterError(f"zeros must be ≥ 0, got {zeros}")
    if fmax is not None:
        ok &= freqs <= positive_float(fmax, "fmax")
    if ok.sum() < nb + na + 1:
        raise ParameterError(f"{ok.sum()} lines cannot fit {nb + na + 1} coefficients")
    w, h = 2 * np.pi * freqs[ok] / fs, H[ok]
    zb = np.exp(-1j * np.outer(w, np.arange(nb + 1)))  # e^{-jωk}, k = 0..nb
    za = np.exp(-1j * np.outer(w, np.arange(1, na + 1)))  # k = 1..na
    a = np.r_[1.0, np.zeros(na)]
    for _ in range(positive_int(iterations, "iterations")):
        weight = 1.0 / np.abs(np.exp(-1j * np.outer(w, np.arange(na + 1))) @ a)
        # B - H (1 + Σ a_k z^-k) = H  →  [zb, -H za] [b; a_1..] = H
        M = np.hstack([zb, -h[:, None] * za]) * weight[:, None]
        rhs = h * weight
        sol, *_ = np.linalg.lstsq(
            np.vstack([M.real, M.imag]), np.r_[rhs.real, rhs.imag], rcond=None
        )
        b, a = sol[: nb + 1], np.r_[1.0, sol[nb + 1 :]]
    p = np.roots(a)
    if np.any(np.abs(p) >= 1):
        # Reflect unstable poles; scale so the magnitude response is unchanged.
        gain = np.prod(np.abs(p[np.abs(p) >= 1]))
        p = np.where(np.abs(p) >= 1, 1 / p.conj(), p)
        a = np.real(np.poly(p))
        b = b / gain
    return TransferFunction(np.asarray(b, float), np.asarray(a, float), fs)


def zmetc_inverse(tf: TransferFunction, taps: int) -> tuple[FirModel, int]:
    """The zero-magnitude-error tracking inverse (eqs 3.8-3.10) as an FIR.

    ``G = B_m B_n / A`` with ``B_m`` holding the minimum-phase zeros and ``B_n`` the
    ``n_n`` others. The inverse ``A / (B_m B̃_n)``, with ``B̃_n`` the coefficient-reversed
    ``B_n`` (its zeros reflected inside the circle), is stable and causal; cascaded with G it
    leaves the all-pass ``B_n / B̃_n``: unit magnitude, a phase error only. Eq 3.10's
    ``z^{n_n}`` is returned as the delay to advance the inverse by. Zeros within 1e-3 of
    the unit circle are pulled to radius 0.999 first (no inverse is stable there).

    Parameters
    ----------
    tf : TransferFunction
    taps : int
        Length of the inverse's impulse response.

    Returns
    -------
    inverse : FirModel
        Taps ``(1, 1, taps)``.
    delay : int
        ``n_n``, the number of non-minimum-phase zeros.
    """
    taps = positive_int(taps, "taps")
    z = tf.zeros
    # A zero on the unit circle has no stable inverse either way: pull it just inside.
    near = np.abs(np.abs(z) - 1.0) < 1e-3
    z = np.where(near, z / np.abs(np.where(near, z, 1.0)) * (1.0 - 1e-3), z)
    outside = np.abs(z) > 1.0
    lead = tf.b[np.flatnonzero(tf.b)[0]] if np.any(tf.b) else 0.0
    if lead == 0:
        raise ParameterError("the transfer function has no zeros polynomial to invert")
    bm = np.real(np.poly(z[~outside]))
    bn = np.real(np.poly(z[outside]))
    denominator = lead * np.convolve(bm, bn[::-1])
    x = np.zeros(taps)
    x[0] = 1.0
    h = scipy.signal.lfilter(tf.a, denominator, x)
    return FirModel(h[None, None, :], tf.fs), int(outside.sum())
