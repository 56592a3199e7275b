"""Time alignment of a measured record to a reference by cross-correlation.

A batch DAQ starts each acquisition an unknown time after the generator; before a measured
response can drive a time-domain update its delay to the reference must come out. One delay
per acquisition is estimated from the cross-correlation summed over channels (they share one
clock), refined to a fraction of a sample by Newton steps on the band-limited correlation, and
removed by a band-limited (FFT) shift.

A sample clock that drifts against the generator stretches the record, so the delay grows
along it; one delay aligns one instant (or one dominant frequency of a sine) and leaves a phase
error that grows with frequency and with distance from it. That is why the thesis drove its
speech experiments with the model in the loop (7.2.3). With ``drift=True`` the delay is
estimated in windows along the record, a line ``lag(t) = lag₀ + d·t`` is fitted to them, and
the measurement is resampled (band-limited) along that line, which removes the latency and the
clock's rate error together.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._arrays import as_signal, positive_float, same_length
from .exceptions import ParameterError

__all__ = ["HALF_TAPS", "Alignment", "align", "resample", "shift", "sinc_kernel"]

HALF_TAPS = 16  # half-length of the windowed-sinc interpolation kernel
_KAISER_BETA = 8.0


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
    drift : float
        The measurement's clock rate error against the reference (a fraction: 1e-6 is
        1 ppm; 0 unless estimated): its delay grows by ``drift`` samples per sample.
    """

    aligned: np.ndarray
    lag: float
    seconds: float
    correlation: float
    drift: float = 0.0

    @property
    def recorded(self) -> np.ndarray:
        """Which samples of ``aligned`` lie within the measured record (bool, shape
        ``(samples,)``); the others are zeros shifted in."""
        m = np.arange(self.aligned.shape[0])
        read = m * (1.0 + self.drift) + self.lag
        return (read >= 0) & (read <= m.size - 1)


def sinc_kernel(frac: np.ndarray) -> np.ndarray:
    """Fractional-delay weights: a Kaiser-windowed sinc (β = 8) with unit DC gain.

    Parameters
    ----------
    frac : ndarray
        Fractional parts of the positions, in [0, 1).

    Returns
    -------
    ndarray, shape ``frac.shape + (2 · HALF_TAPS,)``
        Weights of the samples ``floor(position) - HALF_TAPS + 1 .. floor(position) +
        HALF_TAPS``.
    """
    offsets = np.arange(-HALF_TAPS + 1, HALF_TAPS + 1)
    x = offsets - frac[..., None]
    # sin(π(o - f)) = (-1)^(o+1) sin(πf) for whole o: one sine per position, not per tap.
    sign = np.where(offsets % 2 == 0, -1.0, 1.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        kernel = sign * np.sin(np.pi * frac)[..., None] / (np.pi * x)
    kernel[x == 0] = 1.0
    window = np.kaiser(2 * HALF_TAPS + 1, _KAISER_BETA)
    # The Kaiser window at the continuous offset, interpolated from its samples.
    kernel *= np.interp(x, np.arange(-HALF_TAPS, HALF_TAPS + 1), window, left=0.0, right=0.0)
    return kernel / kernel.sum(axis=-1, keepdims=True)  # unit gain at DC


_TABLE_ROWS = 1024
_table: np.ndarray | None = None


def _kernels(frac: np.ndarray) -> np.ndarray:
    """:func:`sinc_kernel` by linear interpolation in a table of 1025 fractions: the kernel
    is smooth in the fraction, so the error is ~1e-7 of a tap, at a fraction of the cost."""
    global _table
    if _table is None:
        _table = sinc_kernel(np.arange(_TABLE_ROWS + 1) / _TABLE_ROWS)
    at = frac * _TABLE_ROWS
    row = np.minimum(at.astype(np.int64), _TABLE_ROWS - 1)
    w = (at - row)[:, None]
    return _table[row] * (1.0 - w) + _table[row + 1] * w


def resample(x: object, positions: object, block: int = 16384) -> np.ndarray:
    """Band-limited values of ``x`` at fractional sample ``positions`` (zero outside).

    A 32-tap Kaiser-windowed sinc (β = 8) with unit DC gain: accurate to about -60 dB up to
    0.4 of the sample rate.

    Parameters
    ----------
    x : array_like, shape (samples, channels)
    positions : array_like, shape (P,)
        In samples of ``x``; any real values.
    block : int
        Positions evaluated per vectorised step (memory ``block × 32 × channels``).

    Returns
    -------
    ndarray, shape (P, channels)
    """
    a = as_signal(x, "x")
    p_all = np.asarray(positions, dtype=np.float64).ravel()
    out = np.empty((p_all.shape[0], a.shape[1]))
    pad = np.concatenate(
        [np.zeros((HALF_TAPS, a.shape[1])), a, np.zeros((HALF_TAPS + 1, a.shape[1]))]
    )
    offsets = np.arange(-HALF_TAPS + 1, HALF_TAPS + 1)
    for start in range(0, p_all.size, block):
        p = p_all[start : start + block]
        base = np.floor(p)
        idx = base.astype(np.int64)[:, None] + offsets[None, :] + HALF_TAPS
        np.clip(idx, 0, pad.shape[0] - 1, out=idx)
        out[start : start + block] = np.einsum("ijc,ij->ic", pad[idx], _kernels(p - base))
    return out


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


def _lag(y: np.ndarray, d: np.ndarray, limit: int, fractional: bool) -> tuple[float, float]:
    """Delay of ``y`` behind ``d`` within ±``limit`` samples, and the normalised correlation.

    The whole-sample delay is where the correlation *coefficient* over the overlap is
    largest: the raw cross-correlation of a tone peaks at whole periods off the delay
    wherever the overlap is longer (a 440 Hz tone 2,049 samples late was placed 436 early)."""
    k = y.shape[0]
    ey, ed = float(np.sum(y * y)), float(np.sum(d * d))
    n = 1 << int(np.ceil(np.log2(2 * k)))
    spectrum = np.sum(np.fft.rfft(y, n, axis=0) * np.conj(np.fft.rfft(d, n, axis=0)), axis=1)
    cross = np.fft.irfft(spectrum, n)
    lags = np.arange(-limit, limit + 1)
    values = cross[lags % n]
    # Energies over the overlap at each lag: y[L:] with d[:k - L] (L ≥ 0), y[:k + L] with
    # d[-L:] (L < 0).
    head_y = np.concatenate([[0.0], np.cumsum(np.sum(y * y, axis=1))])  # Σ_{t < i} y²
    head_d = np.concatenate([[0.0], np.cumsum(np.sum(d * d, axis=1))])
    late = lags >= 0
    over_y = np.where(late, ey - head_y[np.where(late, lags, 0)], head_y[k + np.minimum(lags, 0)])
    over_d = np.where(late, head_d[k - np.maximum(lags, 0)], ed - head_d[np.where(late, 0, -lags)])
    with np.errstate(divide="ignore", invalid="ignore"):
        coefficient = np.where(over_y * over_d > 0, values / np.sqrt(over_y * over_d), -np.inf)
    i = int(np.argmax(coefficient))
    lag, peak = float(lags[i]), float(values[i])
    if fractional:
        # Refined on the overlap at the whole-sample delay alone: over the whole records the
        # overlap shrinks on one side of the peak, which pulls a broad (low-pass) peak
        # toward it (the linear bench's response, acquired 40 samples late, was placed at
        # 39.75).
        whole = int(lags[i])
        yo, do = (y[whole:], d[: k - whole]) if whole >= 0 else (y[: k + whole], d[-whole:])
        spectrum = np.sum(np.fft.rfft(yo, n, axis=0) * np.conj(np.fft.rfft(do, n, axis=0)), axis=1)
        fraction, peak = _refine(spectrum, n, 0.0)
        lag = whole + fraction
    return lag, peak / np.sqrt(ey * ed)


def align(
    measured: object,
    reference: object,
    *,
    fs: float = 1.0,
    max_lag: float | None = None,
    fractional: bool = True,
    drift: bool = False,
    windows: int = 8,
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
    drift : bool
        Also estimate a clock rate error: the delay in each of ``windows`` windows, a
        line fitted through them (weighted by each window's correlation energy), and the
        measurement resampled along it.
    windows : int
        Windows of the drift estimate (each must hold enough signal to correlate).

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
    if not np.any(y) or not np.any(d):
        raise ParameterError("cannot align on a record that is all zeros")
    lag, correlation = _lag(y, d, limit, fractional)
    if not drift:
        return Alignment(shift(y, lag), lag, lag / fs, correlation)
    windows = int(windows)
    if windows < 2 or k // windows < 16 * HALF_TAPS:
        raise ParameterError(
            f"{windows} windows of {k // windows} samples are too few or too short to follow "
            f"a drifting delay (each needs {16 * HALF_TAPS})"
        )
    edges = np.linspace(0, k, windows + 1).astype(int)
    # Windows search near the whole delay (it is shifted out first), so a periodic signal
    # cannot make a window lock a period away; drift moves the delay by a few samples only.
    whole = round(lag)
    y0 = shift(y, whole)
    centres, lags, weights = [], [], []
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        ys, ds = y0[a:b], d[a:b]
        energy = float(np.sqrt(np.sum(ys * ys) * np.sum(ds * ds)))
        if energy == 0:
            continue
        w_lag, w_corr = _lag(ys, ds, HALF_TAPS, True)
        if w_corr <= 0.3:  # too little common signal in this window to trust its delay
            continue
        centres.append(0.5 * (a + b - 1))
        lags.append(w_lag + whole)
        weights.append(energy * w_corr)
    if len(lags) < 2:
        return Alignment(shift(y, lag), lag, lag / fs, correlation)
    slope, intercept = np.polyfit(centres, lags, 1, w=np.sqrt(weights))
    m = np.arange(k)
    aligned = resample(y, m + intercept + slope * m)
    return Alignment(
        aligned,
        float(intercept),
        float(intercept) / fs,
        float(np.sum(aligned * d) / np.sqrt(np.sum(aligned * aligned) * np.sum(d * d))),
        float(slope),
    )
