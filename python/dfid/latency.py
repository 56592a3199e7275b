"""How far a measurement lags the model's prediction of it: :func:`lag_of`, the lag of a
whole record, and :func:`shift_of`, where within a record the timing moved (the gate's
latency check and the replication's lag warning)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from .models import FirModel

__all__ = ["lag_of", "shift_of"]


def lag_of(response: np.ndarray, model: FirModel, drive: np.ndarray, fs: float) -> float | None:
    """How many samples ``response`` lags ``model``'s prediction of it from ``drive``, when
    a shift explains the miss.

    Compared on first differences (a low-frequency record's correlation peak is too broad to
    place to a sample) over the stretch of at most 2^16 samples where the response is
    largest, the only stretch predicted. A lag counts only when the shifted records
    correlate (above 0.5) and the shift cuts their mismatch ``1 - correlation`` tenfold: a
    DAQ latency does (the acoustic room's from 1.03 to 0.0006), a linear model of a
    nonlinear rig, whose phase error can look like a shift of a few samples, does not (the
    piecewise-linear bench's from 0.04 to 0.013).

    Parameters
    ----------
    response : ndarray, shape (samples, n_outputs)
    model : FirModel
    drive : ndarray, shape (samples, n_inputs)
    fs : float
        Hz.

    Returns
    -------
    float or None
        Samples (positive: the response comes later), or None when no shift explains it.
    """
    from .alignment import align

    k = response.shape[0]
    span = min(k, 1 << 16)
    centre = int(np.argmax(np.einsum("kc,kc->k", response, response)))
    start = min(max(centre - span // 2, 0), k - span)
    lead = min(start, model.n_taps - 1)  # the FIR's memory: the stretch's prediction is exact
    predicted = model.simulate(drive[start - lead : start + span])[lead:]
    y = np.diff(response[start : start + span], axis=0)
    p = np.diff(predicted, axis=0)
    energy = float(np.sqrt(np.sum(y * y) * np.sum(p * p)))
    if energy == 0:
        return None
    limit = min(0.25 * span, 0.1 * fs) / fs
    found = align(y, p, fs=fs, max_lag=limit, fractional=False)
    at_zero = float(np.sum(y * p)) / energy
    decisive = found.correlation > 0.5 and (1 - at_zero) > 10 * (1 - found.correlation)
    return found.lag if decisive else None


#: The least correlation of the measurement's steps with the prediction's at which their
#: shift is placed (below it, noise or a model this unlike the rig places nothing).
SHIFT_CORRELATION = 0.05

#: A shift counts when it cuts the mismatch ``1 - correlation`` of the steps this many times
#: (chosen on benches/python/gate_faults.py: at 1.1 the mild cubic's healthy runs are
#: flagged, at 1.6 a 10 ms jump on a lap target's low-frequency response is missed).
SHIFT_CUT = 1.3

#: A shift at which the prediction's steps come back to correlate with themselves above
#: this is not placed: a record of sines repeats itself there (two tones at 100 and 440 Hz,
#: 245 samples at 12 kHz), and the least change of its phases picks one period or another.
PERIODIC = 0.9

#: The largest share of the prediction from the last run that the change of drive may
#: have for the shift to be placed: a large change's response is the model's guess.
SHIFT_SHARE = 0.25

#: The fraction of the predicted steps' energy below the frequency the steps are smoothed
#: to (their median frequency: healthy shifts within ±1 sample on the spring benches).
STEP_BAND = 0.5


def shift_of(
    response: np.ndarray, prediction: np.ndarray, fs: float, band: np.ndarray | None = None
) -> float | None:
    """How many samples ``response`` is shifted from ``prediction``: the integer shift
    (within 0.1 s) at which their steps correlate best, over the stretch of at most 2^16
    samples where the response is largest.

    On steps (first differences averaged over half a period of their median frequency), the
    shift is placed to a sample even for a low-frequency record, and the noise above that
    band is left out.

    Parameters
    ----------
    response, prediction : ndarray, shape (samples, n_outputs)
    fs : float
        Hz.
    band : ndarray, shape (samples, n_outputs), optional
        A noise-free record whose steps set the band (default ``prediction``; a prediction
        from a noisy measurement needs the model's own).

    Returns
    -------
    float or None
        None when the steps correlate below :data:`SHIFT_CORRELATION` at every shift, or
        the prediction's come back to themselves at the one found (:data:`PERIODIC`).
    """
    from .alignment import align

    k = response.shape[0]
    span = min(k, 1 << 16)
    if span < 8:
        return None
    centre = int(np.argmax(np.einsum("kc,kc->k", response, response)))
    start = min(max(centre - span // 2, 0), k - span)
    p = prediction[start : start + span]
    if not (np.any(np.diff(response[start : start + span], axis=0)) and np.any(np.diff(p, axis=0))):
        return None
    # Steps averaged over half a period of their median frequency (:data:`STEP_BAND`): the
    # band they carry, without the noise above it.
    clean = p if band is None else band[start : start + span]
    power = np.einsum("fc,fc->f", *(2 * [np.abs(np.fft.rfft(np.diff(clean, axis=0), axis=0))]))
    edge = int(np.searchsorted(np.cumsum(power), STEP_BAND * power.sum()))
    width = max(1, int(round(span / (2 * max(edge, 1)))))
    y, p = (_steps(x, width) for x in (response[start : start + span], p))
    found = align(y, p, fs=fs, max_lag=min(0.25 * span, 0.1 * fs) / fs, fractional=False)
    at_zero = float(np.sum(y * p) / np.sqrt(np.sum(y * y) * np.sum(p * p)))
    if found.correlation < SHIFT_CORRELATION:
        return None
    if found.lag != 0 and (1 - at_zero) < SHIFT_CUT * (1 - found.correlation):
        return 0.0  # the shift explains too little of the miss: the model's, not a latency
    if _repeats_at(p, abs(int(found.lag))):
        return None  # the prediction repeats itself at that shift: a sine's periods
    return float(found.lag)


def _repeats_at(p: np.ndarray, lag: int) -> bool:
    """Whether ``p`` ``(samples, channels)`` comes back at ``lag``: its autocorrelation
    there is above :data:`PERIODIC`, after dipping more than 0.5 below that somewhere in
    between (a smooth record's only decays)."""
    if lag < 2:
        return False
    n = p.shape[0]
    spectrum = np.fft.rfft(p, n=2 * n, axis=0)
    r = np.fft.irfft(np.einsum("fc,fc->f", spectrum, spectrum.conj()).real, n=2 * n)[: lag + 1]
    c = r / r[0]
    return bool(c[lag] > PERIODIC and c[1:lag].min() < c[lag] - 0.5)


def _steps(x: np.ndarray, width: int) -> np.ndarray:
    """First differences of ``x`` averaged over ``width`` samples (``x[k + width] - x[k]``,
    over ``width``): a band-pass for placing a shift."""
    return (x[width:] - x[:-width]) / width
