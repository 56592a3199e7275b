"""How a MIMO cost weighs its outputs and scales its inputs: per-output weights from the
target (:func:`output_weights`), per-input scales from the model (:func:`input_scale`).
The methods, the inverse and the reach check share them."""

from __future__ import annotations

import numpy as np

from .exceptions import ParameterError

__all__ = ["input_scale", "output_weights"]


def output_weights(target: np.ndarray, rule: str | np.ndarray | None) -> np.ndarray:
    """Per-output weights ``(N,)`` for the least-squares cost of a MIMO method.

    Outputs in different units (a displacement in m beside an acceleration in m/s²) differ
    by orders of magnitude, and an unweighted cost fits only the largest. ``"target"`` (the
    default of the methods) weights each output by the inverse RMS of its target, so the
    cost is the sum of the per-channel NEEs the thesis reports; ``None`` weights all alike.

    Parameters
    ----------
    target : ndarray, shape (samples, n_outputs)
    rule : {"target", None} or array_like, shape (n_outputs,)

    Returns
    -------
    ndarray, shape (n_outputs,)
        Scaled so the largest weight is 1.
    """
    n = target.shape[1]
    if rule is None:
        return np.ones(n)
    if isinstance(rule, str):
        if rule != "target":
            raise ParameterError(f"output_weights must be 'target', None or an array, got {rule!r}")
        rms = np.sqrt(np.einsum("kc,kc->c", target, target) / target.shape[0])
        w = np.where(rms > 0, 1.0 / np.where(rms > 0, rms, 1.0), 0.0)
        if not w.any():
            return np.ones(n)
    else:
        w = np.broadcast_to(np.asarray(rule, dtype=float), (n,)).copy()
        if not np.isfinite(w).all() or (w < 0).any() or not w.any():
            raise ParameterError("output weights must be finite, ≥ 0 and not all zero")
    return w / w.max()


def input_scale(taps: np.ndarray) -> np.ndarray:
    """Per-input scale ``(M,)`` that gives every input's column of the model unit energy
    (largest scale 1): a drive ``u = s v`` makes the actuators comparable whatever their
    units (a force in N beside a road displacement in m), which a single gradient step or a
    regularization relative to λmax needs.

    Parameters
    ----------
    taps : ndarray, shape (N, M, Q)
    """
    energy = np.sqrt(np.einsum("nmq,nmq->m", taps, taps))
    scale = np.where(energy > 0, 1.0 / np.where(energy > 0, energy, 1.0), 1.0)
    return scale / scale.max()
