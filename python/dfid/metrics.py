"""How close a response is to its target."""

from __future__ import annotations

import numpy as np

from ._arrays import as_signal
from .exceptions import ShapeError

__all__ = ["max_abs_error", "nee", "nee_db"]


def _error_target(error: object, target: object) -> tuple[np.ndarray, np.ndarray]:
    e = as_signal(error, "error")
    d = as_signal(target, "target", e.shape[1])
    if e.shape[0] != d.shape[0]:
        raise ShapeError(f"error has {e.shape[0]} samples but target has {d.shape[0]}")
    return e, d


def nee(error: object, target: object) -> np.ndarray:
    """Normalized error energy (thesis eq 2.51) per channel: ``e·e / d·d``.

    Parameters
    ----------
    error : array_like, shape (samples, channels)
        Target minus response.
    target : array_like, shape (samples, channels)

    Returns
    -------
    ndarray, shape (channels,)
        Linear ratios; a channel whose target is all zero gives 0 if its error is zero too,
        else infinity.
    """
    e, d = _error_target(error, target)
    num = np.einsum("kc,kc->c", e, e)
    den = np.einsum("kc,kc->c", d, d)
    with np.errstate(divide="ignore", invalid="ignore"):
        out = num / den
    out[den == 0] = np.where(num[den == 0] == 0, 0.0, np.inf)
    return out


def nee_db(error: object, target: object) -> np.ndarray:
    """:func:`nee` in dB (``10 log10``): -50 means the error energy is 10⁻⁵ of the target's.

    Parameters
    ----------
    error : array_like, shape (samples, channels)
        Target minus response.
    target : array_like, shape (samples, channels)

    Returns
    -------
    ndarray, shape (channels,)
    """
    with np.errstate(divide="ignore"):
        return 10.0 * np.log10(nee(error, target))


def max_abs_error(error: object) -> np.ndarray:
    """Largest absolute error per channel, in the channel's unit.

    Parameters
    ----------
    error : array_like, shape (samples, channels)

    Returns
    -------
    ndarray, shape (channels,)
    """
    return np.abs(as_signal(error, "error")).max(axis=0)
