"""Drive and target signals: identification noise, chirps, ISO 8608 roads, tapers.

Every generator returns ``(samples, channels)`` float64 in SI units and takes a ``seed``.
"""

from __future__ import annotations

import numpy as np

from ._arrays import as_signal, positive_float, positive_int, rng_from
from .exceptions import ParameterError

__all__ = ["ISO8608_CLASSES", "chirp", "iso8608_road", "taper", "white_pink_noise"]

#: Geometric-mean displacement PSD ``G_d(n0)`` at ``n0 = 0.1`` cycles/m, in m³, per class.
ISO8608_CLASSES = {c: 16e-6 * 4.0**i for i, c in enumerate("ABCDEFGH")}


def _samples(seconds: float, fs: float) -> int:
    seconds = positive_float(seconds, "seconds")
    fs = positive_float(fs, "fs")
    n = int(round(seconds * fs))
    if n < 2:
        raise ParameterError(f"{seconds} s at {fs} Hz is fewer than two samples")
    return n


def _shaped_noise(n: int, fs: float, magnitude, channels: int, rng) -> np.ndarray:
    """Gaussian noise with the amplitude spectrum ``magnitude(f)``, one column per channel."""
    f = np.fft.rfftfreq(n, 1.0 / fs)
    spectrum = np.fft.rfft(rng.standard_normal((n, channels)), axis=0)
    return np.fft.irfft(spectrum * magnitude(f)[:, None], n=n, axis=0)


def white_pink_noise(
    seconds: float,
    fs: float,
    *,
    f1: float = 5.0,
    f2: float = 150.0,
    rms: float = 1.0,
    channels: int = 1,
    rolloff: float = 3.0,
    seed: int | np.random.Generator | None = None,
) -> np.ndarray:
    """The "white-pink" identification drive of thesis Figs 2.3 and 3.5.

    Gaussian, uncorrelated across channels; amplitude spectrum flat to ``f1``, falling at
    20 dB/decade (∝ 1/f) to ``f2``, and faster beyond (∝ f^-(1 + rolloff)), so the
    actuators are not asked for energy above their band. DC is removed.

    Parameters
    ----------
    seconds, fs : float
        Duration (s) and sample rate (Hz).
    f1, f2 : float
        Corner frequencies in Hz, ``0 < f1 < f2``.
    rms : float
        RMS of each channel, in the drive's unit (N for the force benches).
    channels : int
    rolloff : float
        Extra decades of slope above ``f2`` (3 gives -80 dB/decade in all).
    seed : int or Generator, optional

    Returns
    -------
    ndarray, shape (samples, channels)
    """
    n = _samples(seconds, fs)
    f1 = positive_float(f1, "f1")
    f2 = positive_float(f2, "f2")
    if not f1 < f2:
        raise ParameterError(f"f1 ({f1} Hz) must be below f2 ({f2} Hz)")
    rms = positive_float(rms, "rms")
    channels = positive_int(channels, "channels")

    def magnitude(f: np.ndarray) -> np.ndarray:
        m = np.where(f <= f1, 1.0, f1 / np.maximum(f, f1))
        m = np.where(f > f2, (f1 / f2) * (f2 / np.maximum(f, f2)) ** (1.0 + rolloff), m)
        m[0] = 0.0
        return m

    x = _shaped_noise(n, fs, magnitude, channels, rng_from(seed))
    return x * (rms / np.sqrt(np.mean(x**2, axis=0)))


def chirp(
    seconds: float,
    fs: float,
    f0: float,
    f1: float,
    *,
    amplitude: float = 1.0,
) -> np.ndarray:
    """Linear sine sweep from ``f0`` to ``f1`` Hz over ``seconds``.

    Parameters
    ----------
    seconds, fs : float
        Duration (s) and sample rate (Hz).
    f0, f1 : float
        Start and end frequencies in Hz, at most ``fs / 2``.
    amplitude : float

    Returns
    -------
    ndarray, shape (samples, 1)
        ``amplitude · sin(2π (f0 t + (f1 - f0) t² / (2 T)))``.
    """
    n = _samples(seconds, fs)
    f0 = positive_float(f0, "f0", allow_zero=True)
    f1 = positive_float(f1, "f1")
    if isinstance(amplitude, bool) or not isinstance(amplitude, (int, float, np.number)):
        raise ParameterError(f"amplitude must be a number, got {amplitude!r}")
    if not np.isfinite(amplitude):
        raise ParameterError(f"amplitude must be finite, got {amplitude}")
    if max(f0, f1) > fs / 2:
        raise ParameterError(f"a sweep to {max(f0, f1)} Hz aliases at fs = {fs} Hz")
    t = np.arange(n) / fs
    duration = n / fs
    phase = 2 * np.pi * (f0 * t + 0.5 * (f1 - f0) * t**2 / duration)
    return (amplitude * np.sin(phase))[:, None]


def iso8608_road(
    seconds: float,
    fs: float,
    *,
    speed: float,
    road_class: str = "D",
    n_min: float = 0.011,
    n_max: float = 2.83,
    seed: int | np.random.Generator | None = None,
) -> np.ndarray:
    """A road profile of ISO 8608 class A-H traversed at ``speed`` m/s.

    The displacement PSD is ``G_d(n) = G_d(n0) (n / n0)^-2`` in spatial frequency n
    (cycles/m, ``n0 = 0.1``), band-limited to ``[n_min, n_max]``; in time it is
    ``G(f) = G_d(f / v) / v``. The profile is built with random phases and the exact PSD
    amplitude on every frequency line.

    Parameters
    ----------
    seconds, fs : float
        Duration (s) and sample rate (Hz).
    speed : float
        m/s.
    road_class : {"A", ..., "H"}
    n_min, n_max : float
        Spatial band in cycles/m.
    seed : int or Generator, optional

    Returns
    -------
    ndarray, shape (samples, 1)
        Road elevation in m.
    """
    n = _samples(seconds, fs)
    speed = positive_float(speed, "speed")
    n_min = positive_float(n_min, "n_min")
    n_max = positive_float(n_max, "n_max")
    if n_min >= n_max:
        raise ParameterError(f"n_min ({n_min} cycles/m) must be below n_max ({n_max})")
    key = str(road_class).upper()
    if key not in ISO8608_CLASSES:
        raise ParameterError(f"road_class must be one of A-H, got {road_class!r}")
    g0 = ISO8608_CLASSES[key]
    f = np.fft.rfftfreq(n, 1.0 / fs)
    df = fs / n
    spatial = f / speed
    band = (spatial >= n_min) & (spatial <= n_max)
    psd = np.zeros_like(f)
    psd[band] = g0 * (spatial[band] / 0.1) ** -2 / speed
    # One-sided PSD → line amplitude sqrt(2 G df); rfft scaling n / 2 for a cosine of that size.
    amp = np.sqrt(2 * psd * df) * n / 2
    phase = rng_from(seed).uniform(0, 2 * np.pi, f.shape)
    return np.fft.irfft(amp * np.exp(1j * phase), n=n)[:, None]


def taper(signal: object, fs: float, seconds: float, *, end: bool = True) -> np.ndarray:
    """Multiply the first (and last) ``seconds`` of ``signal`` by a half-cosine ramp, so a
    record starts (and ends) at zero smoothly.

    Parameters
    ----------
    signal : array_like, shape (samples, channels)
    fs : float
        Hz.
    seconds : float
        Length of each ramp.
    end : bool
        Also taper the end.

    Returns
    -------
    ndarray, shape (samples, channels)
    """
    x = as_signal(signal, "signal").copy()
    n = int(round(positive_float(seconds, "seconds") * positive_float(fs, "fs")))
    if 2 * n > x.shape[0] if end else n > x.shape[0]:
        raise ParameterError(f"a {seconds} s taper does not fit a {x.shape[0] / fs} s record")
    ramp = 0.5 - 0.5 * np.cos(np.pi * np.arange(n) / n)
    x[:n] *= ramp[:, None]
    if end:
        x[x.shape[0] - n :] *= ramp[::-1, None]
    return x
