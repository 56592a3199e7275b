"""Time alignment of a measured record to a reference by cross-correlation.

A batch DAQ starts each acquisition an unknown time after the generator; before a measured
response can drive a time-domain update its delay to the reference must come out. One delay
per acquisition is estimated from the cross-correlation summed over channels (they share one
clock), refined to a fraction of a sample by Newton steps on the band-limited correlation, and
removed by a band-limited (FFT) shift.

What this cannot fix: a sample clock that drifts against the generator stretches the record,
so the delay grows along it; one delay aligns one instant (or one dominant frequency of a
sine) and leaves a phase error that grows with frequency and with distance from it. That is
why the thesis drove its speech experiments with the model in the loop (7.2.3); see
:func:`dfid.acoustic.model_in_the_loop`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._arrays import as_signal, positive_float, same_length
from .exceptions import ParameterError

__all__ = ["Alignment", "align", "shift"]


@dataclass(frozen=True)
class Alignment:
    """The result of :func:`align`.

    Attributes
    ----------
    aligned : ndarray, shape (samples, channels)
        The measured record advanced by ``lag`` (zeros shifted in at the end).
    lag : float
        Samples by which the measurement lagged the reference (positive: it came late).
    seconds : float
        ``lag / fs``.
    correlation : float
        Normalised cross-correlation at the lag, in [-1, 1].
    """

    aligned: np.ndarray
    lag: float
    seconds: float
    correlation: float


def shift(x: object, lag: float) -> np.ndarray:
    """Advance ``x`` by ``lag`` samples (fractional allowed), zero-filled, band-limited.

    Parameters
    ----------
    x : array_like, shape (samples, channels)
    lag : float
        Samples; positive moves the record earlier.

    Returns
    -------
    ndarray, shape (samples, channels)
    """
    a = as_signal(x, "x")
    k = a.shape[0]
    n = 1 << int(np.ceil(np.log2(2 * k)))  # zero padding keeps the shift from wrapping
    f = np.fft.rfftfreq(n)
    spec = np.fft.rfft(a, n, axis=0) * np.exp(2j * np.pi * f * lag)[:, None]
    out = np.fft.irfft(spec, n, axis=0)[:k]
    whole = int(np.floor(lag))
    if whole > 0:
        out[k - whole :] = 0.0
    elif whole < 0:
        out[: min(-whole, k)] = 0.0
    return out


def _refine(spectrum: np.ndarray, n: int, lag: float, steps: int = 6) -> tuple[float, float]:
    """Newton steps on the band-limited cross-correlation ``c(τ) = Re Σ_f w S(f) e^{jωτ}``
    from the whole-sample peak: an unbiased fractional delay, where a parabola through three
    samples of the peak is biased toward the nearest sample. Returns ``(τ, c(τ))``."""
    omega = 2 * np.pi * np.fft.rfftfreq(n)
    w = np.full(omega.size, 2.0)
    w[0] = 1.0
    if n % 2 == 0:
        w[-1] = 1.0
    s = w * spectrum
    tau = lag
    for _ in range(steps):
        rot = s * np.exp(1j * omega * tau)
        d1 = -np.sum(omega * rot.imag)
        d2 = -np.sum(omega**2 * rot.real)
        if d2 >= 0:
            break
        step = -d1 / d2
        tau += float(np.clip(step, -0.5, 0.5))
        if abs(step) < 1e-9:
            break
    if abs(tau - lag) > 1.0:
        tau = lag
    return tau, float(np.sum((s * np.exp(1j * omega * tau)).real) / n)


def align(
    measured: object,
    reference: object,
    *,
    fs: float = 1.0,
    max_lag: float | None = None,
    fractional: bool = True,
) -> Alignment:
    """Estimate the delay of ``measured`` behind ``reference`` and remove it.

    Parameters
    ----------
    measured, reference : array_like, shape (samples, channels)
        The same channels over the same number of samples.
    fs : float
        Sample rate (Hz), for ``seconds`` and ``max_lag``.
    max_lag : float, optional
        Largest delay to consider, in seconds either way (default: a quarter of the record).
    fractional : bool
        Refine the peak to a fraction of a sample.

    Returns
    -------
    Alignment

    Raises
    ------
    ParameterError
        A record is all zeros: there is nothing to align on.
    """
    y = as_signal(measured, "measured")
    d = as_signal(reference, "reference", y.shape[1])
    same_length(y, d, "measured", "reference")
    fs = positive_float(fs, "fs")
    k = y.shape[0]
    limit = k // 4 if max_lag is None else int(positive_float(max_lag, "max_lag") * fs)
    limit = max(1, min(limit, k - 1))
    ey, ed = float(np.sum(y * y)), float(np.sum(d * d))
    if ey == 0 or ed == 0:
        raise ParameterError("cannot align on a record that is all zeros")
    n = 1 << int(np.ceil(np.log2(2 * k)))
    spectrum = np.sum(np.fft.rfft(y, n, axis=0) * np.conj(np.fft.rfft(d, n, axis=0)), axis=1)
    cross = np.fft.irfft(spectrum, n)
    lags = np.arange(-limit, limit + 1)
    values = cross[lags % n]
    i = int(np.argmax(values))
    lag, peak = float(lags[i]), float(values[i])
    if fractional:
        lag, peak = _refine(spectrum, n, lag)
    return Alignment(
        aligned=shift(y, lag),
        lag=lag,
        seconds=lag / fs,
        correlation=peak / np.sqrt(ey * ed),
    )
