"""Delayed FIR inverses of a model, by Fx-LMS (thesis 2.3) or least squares, the ZMETC
stable inverse of a transfer function (3.4.2, eqs 3.8-3.10), and the model-inverse cascade
that checks them (Figs 3.10, 6.5)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .. import _core
from .._arrays import as_signal, check_memory, positive_float, positive_int, whole
from .._lazy import lazy
from ..exceptions import ParameterError, ShapeError
from ..models import FirModel, TransferFunction

if TYPE_CHECKING:
    import scipy.signal
else:
    scipy = lazy("scipy")

__all__ = ["cascade", "fxlms_inverse", "lstsq_inverse", "zmetc_inverse"]


def cascade(model: FirModel, inverse: FirModel) -> np.ndarray:
    """The model followed by its inverse: ``C[o, n] = Σ_m ĝ_om * w_mn`` (thesis Figs 3.10, 6.5).

    Parameters
    ----------
    model : FirModel
        Taps ``(N, M, Q)``.
    inverse : FirModel
        Taps ``(M, N, L)``.

    Returns
    -------
    ndarray, shape (N, N, Q + L - 1)
        Ideally a unit impulse at the inverse's delay on the diagonal and zero elsewhere.
    """
    import scipy.signal

    g, w = model.taps, inverse.taps
    if w.shape[0] != g.shape[1] or w.shape[1] != g.shape[0]:
        raise ShapeError(
            f"an inverse of a {g.shape[:2]} model must be {g.shape[1::-1]}, got {w.shape[:2]}"
        )
    n, m = g.shape[:2]
    out = np.zeros((n, n, g.shape[2] + w.shape[2] - 1))
    for o in range(n):
        for j in range(n):
            for i in range(m):
                out[o, j] += scipy.signal.fftconvolve(g[o, i], w[i, j])
    return out


def _model(model: object) -> FirModel:
    if not isinstance(model, FirModel):
        raise ParameterError(f"model must be a dfid.FirModel, got {type(model).__name__}")
    return model


def fxlms_inverse(
    model: FirModel,
    taps: int,
    delay: int,
    reference: object,
    *,
    dither_snr_db: float | None = 1.0,
    mu: float | None = None,
    safety: float = 0.5,
    passes: int = 20,
    seed: int | np.random.Generator | None = 0,
) -> FirModel:
    """A delayed inverse of ``model`` adapted by Filtered-x LMS (thesis 2.3.2.2, 3.4.2).

    The reference (the thesis uses the target itself, plus white dither at an SNR of 1 dB)
    is filtered through the model, and an ``(M, N, taps)`` FIR bank is adapted so that the
    model followed by it reproduces the reference ``delay`` samples late (eqs 2.34-2.36).
    Run in Rust, MIMO included (all outputs share the inverse's weights).

    Parameters
    ----------
    model : FirModel
        Taps ``(N, M, Q)``.
    taps : int
        Inverse length L.
    delay : int
        Δ in samples (a rule of thumb is L / 2 or more for a lightly damped plant).
    reference : array_like, shape (samples, N)
    dither_snr_db : float, optional
        White Gaussian dither added to the reference at this SNR (None: none).
    mu : float, optional
        Step; default ``safety / (L Σ power of the filtered references)``.
    safety : float
    passes : int
    seed : int or Generator, optional
        Seeds the dither.

    Returns
    -------
    FirModel
        Taps ``(M, N, L)``; ``nee_history`` holds the cascade's NEE per pass.
    """
    from .._arrays import rng_from

    model = _model(model)
    r = as_signal(reference, "reference", model.n_outputs)
    if not np.any(r):
        raise ParameterError("reference is all zeros: it excites nothing to invert")
    taps = positive_int(taps, "taps")
    check_memory(
        4 * 8 * taps * model.n_inputs * model.n_outputs,
        f"an Fx-LMS inverse of {model.n_inputs} x {model.n_outputs} x {taps} taps",
    )
    delay = whole(delay, "delay")
    passes = positive_int(passes, "passes")
    check_memory(8 * passes * model.n_outputs, f"an NEE history of {passes} passes")
    if dither_snr_db is not None:
        rms = np.sqrt(np.mean(r**2, axis=0))
        r = r + rng_from(seed).standard_normal(r.shape) * rms / 10 ** (dither_snr_db / 20)
    if mu is None:
        filtered = model.simulate(np.repeat(r, model.n_inputs, axis=1)[:, : model.n_inputs])
        power = float(np.mean(filtered**2)) * model.n_outputs * model.n_inputs
        mu = positive_float(safety, "safety") / (taps * power)
    mu = positive_float(mu, "mu")
    w, nee = _core.fxlms_inverse(model.taps, r, taps, delay, mu, passes)
    return FirModel(w, model.fs, nee)


def lstsq_inverse(model: FirModel, taps: int, delay: int, *, ridge: float = 1e-8) -> FirModel:
    """The regularized least-squares delayed inverse: the ``(M, N, taps)`` bank W minimising
    ``‖Ĝ * W - δ(t - delay) I‖² + ridge ‖W‖²`` over the whole cascade.

    Solved as a least-squares FIR fit whose "drive" is the model's own impulse response (one
    record per output, separated by silence), so the exact normal equations of
    :func:`lstsq` apply. It inverts the whole band the model transmits; the Fx-LMS inverse
    only the band its reference excites.

    Parameters
    ----------
    model : FirModel
    taps : int
        Inverse length L.
    delay : int
        Δ in samples.
    ridge : float
        Relative Tikhonov weight.

    Returns
    -------
    FirModel
        Taps ``(M, N, L)``.
    """
    model = _model(model)
    taps = positive_int(taps, "taps")
    check_memory(
        8 * ((model.n_outputs * taps) ** 2 + 4 * model.n_outputs * model.n_inputs * taps),
        f"a least-squares inverse of {model.n_outputs} outputs x {taps} taps",
    )
    delay = whole(delay, "delay")
    if not delay < taps + model.n_taps - 1:
        raise ParameterError(f"delay must be in [0, {taps + model.n_taps - 1}), got {delay}")
    n, m, q = model.taps.shape
    span = q + taps - 1
    x = np.zeros((n * (span + taps), m))
    d = np.zeros((n * (span + taps), n))
    for o in range(n):
        start = o * (span + taps)
        x[start : start + q] = model.taps[o].T
        d[start + delay, o] = 1.0
    h = _core.lstsq_fit(x, d, taps, positive_float(ridge, "ridge", allow_zero=True))
    return FirModel(np.ascontiguousarray(h.transpose(1, 0, 2)), model.fs)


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
        Where the cascade with ``tf`` peaks: ``n_n``, the number of non-minimum-phase
        zeros, plus the pure delay of ``tf`` (its leading zero coefficients of b).
    """
    if not isinstance(tf, TransferFunction):
        raise ParameterError(f"tf must be a dfid.TransferFunction, got {type(tf).__name__}")
    taps = positive_int(taps, "taps")
    check_memory(8 * 4 * taps, f"an inverse of {taps} taps")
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
    # Leading zero coefficients of b are a pure delay the inverse leaves in place.
    return FirModel(h[None, None, :], tf.fs), int(outside.sum()) + int(np.flatnonzero(tf.b)[0])
