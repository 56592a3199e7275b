"""Rainflow counting and Basquin pseudo-damage."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .. import _core, threads
from .._arrays import as_signal, positive_float
from .._lazy import lazy
from ..exceptions import ParameterError
from .errors import _pair, _rows

if TYPE_CHECKING:
    from scipy import signal as sps
else:
    sps = lazy("scipy.signal")


def rainflow(signal: object) -> tuple[np.ndarray, np.ndarray]:
    """Rainflow cycle counting of one channel, ASTM E1049-85 section 5.4.4 (in Rust).

    Parameters
    ----------
    signal : array_like, shape (samples,) or (samples, 1)

    Returns
    -------
    ranges : ndarray, shape (n,)
        Cycle ranges, in the signal's unit.
    counts : ndarray, shape (n,)
        1.0 for a full cycle, 0.5 for a half cycle (the residue is counted as halves).
    """
    x = as_signal(signal, "signal", 1)
    return _core.rainflow_count(np.ascontiguousarray(x[:, 0]))


def pseudo_damage(signal: object, exponent: float = 5.0) -> np.ndarray:
    """Relative fatigue damage per channel: ``Σ n_i · S_i^m`` over rainflow cycles.

    A Basquin S-N curve ``N = C S^-m`` with Miner's rule makes damage proportional to this
    sum; the unknown constant ``C`` cancels in :func:`pseudo_damage_ratio`.

    Parameters
    ----------
    signal : array_like, shape (samples, channels)
    exponent : float
        Basquin exponent m (3-5 for welded steel, 5-8 for components; 5 by default).

    Returns
    -------
    ndarray, shape (channels,)
    """
    x = as_signal(signal, "signal")
    return _damage_of_rows(_rows(x), positive_float(exponent, "exponent"))


def _damage_of_rows(rows: np.ndarray, m: float) -> np.ndarray:
    """:func:`pseudo_damage` of the channels ``rows`` ``(channels, samples)``."""
    return np.array(threads.map_channels(lambda c: _core.rainflow_damage(rows[c], m), len(rows)))


def pseudo_damage_ratio(response: object, target: object, exponent: float = 5.0) -> np.ndarray:
    """Pseudo-damage of the response over that of the target, per channel (1 is a match).

    Parameters
    ----------
    response, target : array_like, shape (samples, channels)
    exponent : float
        Basquin exponent.

    Returns
    -------
    ndarray, shape (channels,)
    """
    y, d = _pair(response, target)
    with np.errstate(divide="ignore", invalid="ignore"):
        return pseudo_damage(y, exponent) / pseudo_damage(d, exponent)


def damage_in_time(signal: object, window: int, exponents: object = (5.0,)) -> np.ndarray:
    """Where in time each channel's pseudo-damage falls: per window, the damage of the
    rainflow cycles that reverse in it (each cycle's split in halves between the windows
    of its two reversals), for every Basquin exponent (in Rust).

    A window's share is what cutting it out would lose of the cycles that begin or end in
    it; summed over the windows, each exponent gives :func:`pseudo_damage` exactly.

    Parameters
    ----------
    signal : array_like, shape (samples, channels)
    window : int
        Samples per window; the last window is shorter.
    exponents : sequence of float
        Basquin exponents m.

    Returns
    -------
    ndarray, shape (windows, channels, exponents)
    """
    x = as_signal(signal, "signal")
    ms = _exponents(exponents)
    if isinstance(window, bool) or not isinstance(window, (int, np.integer)) or window < 1:
        raise ParameterError(f"window must be a whole number of samples ≥ 1, got {window!r}")
    return damage_of_rows_in_time(_rows(x), int(window), ms)


def repeated_damage(signal: object, exponents: object = (5.0,)) -> np.ndarray:
    """Each channel's pseudo-damage per pass of ``signal`` played over and over, as a block of
    a durability schedule is: rainflow over one period rearranged to start and end at the
    channel's largest ``|value|`` (ASTM E1049-85's repeated history), so that every cycle
    closes, the largest among them, where :func:`pseudo_damage` of one pass leaves them as
    half cycles. ``N`` passes in a row have ``N`` times this damage but for their first one.

    Parameters
    ----------
    signal : array_like, shape (samples, channels)
        One pass.
    exponents : sequence of float
        Basquin exponents m.

    Returns
    -------
    ndarray, shape (channels, exponents)
    """
    x = as_signal(signal, "signal")
    ms = _exponents(exponents)
    rows = _rows(x)
    start = np.abs(rows).argmax(axis=1)
    period = np.stack([np.r_[r[k:], r[: k + 1]] for r, k in zip(rows, start, strict=True)])
    return damage_of_rows_in_time(period, period.shape[1], ms)[0]


def _exponents(exponents: object) -> np.ndarray:
    ms = np.atleast_1d(np.asarray(exponents, dtype=float))
    if ms.ndim != 1 or ms.size == 0:
        raise ParameterError(f"exponents must be one or more numbers, got {exponents!r}")
    for m in ms:
        positive_float(m, "exponent")
    return ms


def damage_of_rows_in_time(rows: np.ndarray, window: int, exponents: np.ndarray) -> np.ndarray:
    """:func:`damage_in_time` of the channels ``rows`` ``(channels, samples)``, contiguous,
    with its arguments checked: ``(windows, channels, exponents)``."""
    per = threads.map_channels(
        lambda c: _core.rainflow_window_damage(rows[c], exponents, window), len(rows)
    )
    return np.stack(per, axis=1)
