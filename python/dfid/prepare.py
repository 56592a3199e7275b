"""Target preparation: what a measured road load goes through before it becomes a target.

A recorded service load carries what no rig should chase: sensor offsets and drift, content
outside the band the rig and its model cover, a sample rate that is not the rig's, abrupt
starts, and the marks of a failing channel (drop-outs, spikes). :func:`prepare` checks for
the latter and removes the former, in that order.
"""

from __future__ import annotations

from fractions import Fraction
from typing import TYPE_CHECKING

import numpy as np

from ._arrays import as_signal, positive_float
from ._lazy import lazy
from .exceptions import ParameterError
from .io import TimeHistory
from .signals import taper

if TYPE_CHECKING:
    import scipy.signal
else:
    scipy = lazy("scipy")

__all__ = ["DETRENDS", "TargetDefectError", "check", "prepare"]

DETRENDS = ("constant", "linear", "none")


class TargetDefectError(ParameterError):
    """A target channel holds a drop-out or a spike (the message names the sample)."""


def check(
    x: object,
    fs: float,
    *,
    dropout: float | None = 0.1,
    spike: float | None = 10.0,
    names=None,
) -> None:
    """Raise :class:`TargetDefectError` at the first drop-out or spike of any channel.

    - A **drop-out** is the signal holding exactly one value for ``dropout`` seconds or
      longer inside the record (a flat line that touches neither end: a lost sensor, or a
      saturated one holding its full scale). Leading and trailing constants (a record that
      starts or ends at rest) are not drop-outs.
    - A **spike** is a single sample that jumps away from both of its neighbours, in
      opposite directions, by more than ``spike`` times the channel's robust spread of
      sample-to-sample steps (1.4826 × their median absolute value): a glitch no physical
      signal makes in one sample and undoes in the next.

    Parameters
    ----------
    x : array_like, shape (samples, channels)
    fs : float
        Hz.
    dropout : float or None
        Shortest flat run (s) that is a drop-out; None skips the check.
    spike : float or None
        Threshold in robust step spreads; None skips the check.
    names : sequence of str, optional
        Channel names for the message.

    Raises
    ------
    TargetDefectError
        Naming the channel, what was found and the sample index.
    """
    u = as_signal(x, "target")
    fs = positive_float(fs, "fs")
    run_min = None if dropout is None else max(3, round(positive_float(dropout, "dropout") * fs))
    threshold = None if spike is None else positive_float(spike, "spike")
    k = u.shape[0]
    for c in range(u.shape[1]):
        name = names[c] if names else f"channel {c}"
        col = u[:, c]
        step = np.diff(col)
        # Runs of zero steps: steps a..b-1 zero means samples a..b hold one value.
        edges = np.diff(np.concatenate([[0], (step == 0).astype(np.int8), [0]]))
        for a, b in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1), strict=True):
            if run_min is not None and b - a + 1 >= run_min and a > 0 and b < k - 1:
                raise TargetDefectError(
                    f"{name}: a drop-out: the signal holds {col[a]:.6g} for "
                    f"{(b - a + 1) / fs:g} s from sample {a}"
                )
        if threshold is None or k < 3:
            continue
        spread = 1.4826 * np.median(np.abs(step))
        if spread == 0:
            continue
        up, down = step[:-1], -step[1:]  # x[i] - x[i-1] and x[i] - x[i+1]
        isolated = (np.sign(up) == np.sign(down)) & (
            np.minimum(np.abs(up), np.abs(down)) > threshold * spread
        )
        hits = np.flatnonzero(isolated)
        if hits.size:
            i = int(hits[0]) + 1
            raise TargetDefectError(
                f"{name}: a spike: sample {i} jumps to {col[i]:.6g} from {col[i - 1]:.6g} and "
                f"back to {col[i + 1]:.6g} ({min(abs(up[i - 1]), abs(down[i - 1])) / spread:.0f} "
                "times the channel's typical step)"
            )


def prepare(
    target: TimeHistory | object,
    fs: float | None = None,
    *,
    rig_fs: float | None = None,
    detrend: str = "constant",
    band: tuple[float | None, float | None] | None = None,
    taper_seconds: float | None = None,
    dropout: float | None = 0.1,
    spike: float | None = 10.0,
) -> TimeHistory:
    """A measured record made into a target: checked, then detrended, band-passed,
    resampled to the rig's rate and tapered (each step optional).

    Parameters
    ----------
    target : TimeHistory or array_like, shape (samples, channels)
    fs : float, optional
        Hz; required for an array (a TimeHistory carries its own).
    rig_fs : float, optional
        Resample to this rate (Hz) by polyphase filtering (``scipy.signal.resample_poly``,
        its Kaiser anti-alias filter); the ratio must be a fraction with a denominator of at
        most 1000.
    detrend : {"constant", "linear", "none"}
        Remove each channel's mean, or its least-squares line (drift), or nothing.
    band : (float or None, float or None), optional
        Zero-phase band-pass (Hz): 4th-order Butterworth run forward and back (8th-order
        magnitude, no phase); ``(low, None)`` is a high-pass, ``(None, high)`` a low-pass.
    taper_seconds : float, optional
        Half-cosine fade in and out of this length (s), applied last (at the rig's rate).
    dropout : float or None
        Drop-out check (see :func:`check`), s; None skips it.
    spike : float or None
        Spike check threshold (see :func:`check`); None skips it.

    Returns
    -------
    TimeHistory
        At ``rig_fs`` when given, with the target's names and units.

    Raises
    ------
    TargetDefectError
        A drop-out or a spike, with its channel and sample.
    ParameterError
        An option out of range (a band edge at or above Nyquist, a rate ratio that is no
        simple fraction, a taper longer than half the record).
    """
    if isinstance(target, TimeHistory):
        history = target
    else:
        if fs is None:
            raise ParameterError("prepare needs fs for an array target")
        history = TimeHistory(as_signal(target, "target"), fs)
    x, rate = history.data, history.fs
    check(x, rate, dropout=dropout, spike=spike, names=history.names)
    if detrend not in DETRENDS:
        raise ParameterError(f"detrend must be one of {', '.join(DETRENDS)}, got {detrend!r}")
    if detrend != "none":
        x = scipy.signal.detrend(x, axis=0, type=detrend)
    if band is not None:
        x = _band_pass(x, rate, band)
    if rig_fs is not None:
        x, rate = _resample(x, rate, positive_float(rig_fs, "rig_fs"))
    if taper_seconds is not None:
        x = taper(x, rate, taper_seconds)
    return TimeHistory(np.ascontiguousarray(x), rate, history.names, history.units)


def _band_pass(x: np.ndarray, fs: float, band) -> np.ndarray:
    lo, hi = band
    nyquist = fs / 2
    for edge in (lo, hi):
        if edge is not None and not 0 < edge < nyquist:
            raise ParameterError(f"band edges must be in (0, {nyquist:g}) Hz, got {band}")
    if lo is not None and hi is not None and lo >= hi:
        raise ParameterError(f"band must be increasing, got {band}")
    if lo is None and hi is None:
        return x
    if lo is None:
        sos = scipy.signal.butter(4, hi, "lowpass", fs=fs, output="sos")
    elif hi is None:
        sos = scipy.signal.butter(4, lo, "highpass", fs=fs, output="sos")
    else:
        sos = scipy.signal.butter(4, [lo, hi], "bandpass", fs=fs, output="sos")
    return scipy.signal.sosfiltfilt(sos, x, axis=0)


def _resample(x: np.ndarray, fs: float, to: float) -> tuple[np.ndarray, float]:
    if np.isclose(fs, to, rtol=1e-12):
        return x, fs
    ratio = Fraction(to / fs).limit_denominator(1000)
    if abs(float(ratio) - to / fs) > 1e-9 * (to / fs):
        raise ParameterError(
            f"cannot resample {fs:g} Hz to {to:g} Hz: the ratio is no fraction with a "
            "denominator of at most 1000"
        )
    y = scipy.signal.resample_poly(x, ratio.numerator, ratio.denominator, axis=0)
    return y, to
