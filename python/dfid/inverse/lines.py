"""Regularized line-by-line inverses of a frequency response (truncated SVD, Tikhonov by
GCV or the L-curve), the response a model gives on a record's lines, and the full inverse
step a TWR controller plays first (:func:`initial_drive`)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from .._arrays import as_signal, positive_float
from .._lazy import lazy
from ..exceptions import ParameterError, ShapeError
from ..models import FirModel, Frf
from ..scaling import output_weights as weights_of

if TYPE_CHECKING:
    import scipy.signal
else:
    scipy = lazy("scipy")

__all__ = [
    "RULES",
    "LineInverse",
    "initial_drive",
    "line_inverse",
    "record_inverse",
    "response_on_lines",
    "weighted_inverse",
]


#: The regularization rules of :func:`line_inverse`.
RULES = ("truncate", "tikhonov", "gcv", "lcurve")

#: The λ grid GCV and the L-curve search, relative to the largest singular value (its
#: squares are the ridges, 1e-16 ... 1).
_LAMBDA_GRID = np.logspace(-8, 0, 81)


@dataclass(frozen=True)
class LineInverse:
    """A regularized pseudo-inverse of a frequency response, line by line.

    Attributes
    ----------
    pinv : ndarray, shape (F, n_inputs, n_outputs), complex
        Zero on the lines left out.
    ridge : float or None
        The Tikhonov λ² used, relative to the square of the largest singular value over the
        kept lines (None when truncating).
    kept : ndarray of bool, shape (F,)
        The lines inverted (the band, and those the caller marked valid).
    """

    pinv: np.ndarray
    ridge: float | None
    kept: np.ndarray


def line_inverse(
    H: np.ndarray,
    *,
    rule: str = "gcv",
    rcond: float = 1e-3,
    ridge: float | None = None,
    rhs: np.ndarray | None = None,
    valid: np.ndarray | None = None,
) -> LineInverse:
    """Regularized pseudo-inverse of ``H`` on every line (eqs 2.31-2.33 and beyond).

    With ``H(f) = U S Vᴴ``, every scheme is ``H⁺ = V diag(φᵢ / sᵢ) Uᴴ`` with filter factors
    ``φᵢ``:

    - ``"truncate"``: ``φᵢ = 1`` for ``sᵢ ≥ rcond · s₁(f)``, else 0 (the thesis's SVD
      inverse, line by line);
    - ``"tikhonov"``: ``φᵢ = sᵢ² / (sᵢ² + λ²)`` with ``λ² = ridge · max_f s₁²`` one value
      over the kept lines, so the lines the plant barely transmits are damped most (the
      ``ridge`` of :class:`dfid.NewtonILC` and :class:`dfid.FreqILC` alike);
    - ``"gcv"``: Tikhonov with ``ridge`` chosen by generalized cross-validation over every
      kept line at once, on the right-hand side ``rhs`` (the target's spectrum): it
      minimizes ``Σ_f ‖(I - H H⁺) d‖² / (Σ_f trace(I - H H⁺))²`` (Golub, Heath & Wahba,
      Technometrics 21, 1979);
    - ``"lcurve"``: Tikhonov with ``ridge`` at the corner (largest curvature) of the log
      residual norm against the log solution norm (Hansen, SIAM Review 34, 1992).

    The search runs over ``ridge`` in 1e-16 ... 1 (81 points, log spaced).

    Parameters
    ----------
    H : ndarray, shape (F, n_outputs, n_inputs), complex
    rule : {"truncate", "tikhonov", "gcv", "lcurve"}
    rcond : float
        For ``"truncate"``.
    ridge : float, optional
        For ``"tikhonov"`` (relative to the square of the largest singular value).
    rhs : ndarray, shape (F, n_outputs), complex, optional
        For ``"gcv"`` and ``"lcurve"``.
    valid : ndarray of bool, shape (F,), optional
        Lines that may be inverted (a band, a coherence test); the others get zero.

    Returns
    -------
    LineInverse
    """
    if rule not in RULES:
        raise ParameterError(f"rule must be one of {', '.join(RULES)}, got {rule!r}")
    H = np.asarray(H, dtype=complex)
    if H.ndim != 3:
        raise ShapeError(f"H must be (lines, outputs, inputs), got shape {H.shape}")
    kept = np.ones(H.shape[0], bool) if valid is None else np.asarray(valid, bool).copy()
    U, s, Vh = np.linalg.svd(H, full_matrices=False)
    chosen: float | None = None
    if rule == "truncate":
        keep = s > positive_float(rcond, "rcond") * s[:, :1]
        factors = np.where(keep, 1.0, 0.0)
    else:
        scale = float(s[kept, 0].max()) if kept.any() else 1.0
        if rule == "tikhonov":
            if ridge is None:
                raise ParameterError('rule="tikhonov" needs ridge')
            chosen = positive_float(ridge, "ridge")
            # sqrt(x²) is x exactly: a session recorded with λ (before the ridge) replays.
            lam = math.sqrt(chosen)
        else:
            if rhs is None:
                raise ParameterError(f'rule="{rule}" needs rhs')
            lam = _choose_lambda(U[kept], s[kept], np.asarray(rhs)[kept], scale, rule)
            chosen = lam**2
        factors = s**2 / (s**2 + (lam * scale) ** 2)
    with np.errstate(divide="ignore", invalid="ignore"):
        gain = np.where(s > 0, factors / np.where(s > 0, s, 1.0), 0.0)
    pinv = np.einsum("fmk,fk,fnk->fmn", Vh.conj().transpose(0, 2, 1), gain, U.conj())
    pinv[~kept] = 0.0
    return LineInverse(pinv, chosen, kept)


def _choose_lambda(U: np.ndarray, s: np.ndarray, rhs: np.ndarray, scale: float, rule: str) -> float:
    """λ (relative to ``scale``) by GCV or the L-curve over the lines given."""
    if rhs.shape != U.shape[:2]:
        raise ShapeError(f"rhs must be (lines, outputs) = {U.shape[:2]}, got {rhs.shape}")
    beta = np.einsum("fnk,fn->fk", U.conj(), rhs)  # Uᴴ d per line
    outside = float(np.sum(np.abs(rhs) ** 2) - np.sum(np.abs(beta) ** 2))  # beyond range(H)
    n = U.shape[1]
    residual, solution, trace = [], [], []
    for rel in _LAMBDA_GRID:
        phi = s**2 / (s**2 + (rel * scale) ** 2)
        residual.append(float(np.sum(np.abs((1 - phi) * beta) ** 2)) + max(outside, 0.0))
        with np.errstate(divide="ignore", invalid="ignore"):
            coef = np.where(s > 0, phi / np.where(s > 0, s, 1.0), 0.0)
        solution.append(float(np.sum(np.abs(coef * beta) ** 2)))
        trace.append(float(np.sum(n - phi.sum(axis=1))))
    r, x, t = np.array(residual), np.array(solution), np.array(trace)
    if rule == "gcv":
        with np.errstate(divide="ignore", invalid="ignore"):
            g = np.where(t > 0, r / t**2, np.inf)
        return float(_LAMBDA_GRID[int(np.argmin(g))])
    # L-curve: the largest curvature of (log r, log x) along log λ.
    lr, lx = np.log(np.maximum(r, 1e-300)), np.log(np.maximum(x, 1e-300))
    t_ = np.log(_LAMBDA_GRID)
    d1r, d1x = np.gradient(lr, t_), np.gradient(lx, t_)
    d2r, d2x = np.gradient(d1r, t_), np.gradient(d1x, t_)
    with np.errstate(divide="ignore", invalid="ignore"):
        kappa = (d1r * d2x - d2r * d1x) / (d1r**2 + d1x**2) ** 1.5
    kappa = np.nan_to_num(kappa, nan=-np.inf)
    return float(_LAMBDA_GRID[int(np.argmax(kappa))])


def response_on_lines(
    frf: Frf | FirModel, freqs: np.ndarray, coherence_min: float = 0.75
) -> tuple[np.ndarray, np.ndarray]:
    """A frequency response on the lines ``freqs`` (Hz): an FIR model evaluated exactly, an
    estimate interpolated (real and imaginary parts). Returns ``H (F, n, m)`` and the lines
    it can be trusted on: all of an FIR's; an estimate's within its range where every
    output's coherence reaches ``coherence_min``.

    Parameters
    ----------
    frf : Frf or FirModel
    freqs : ndarray, shape (F,)
    coherence_min : float

    Returns
    -------
    H : ndarray, shape (F, n_outputs, n_inputs), complex
    ok : ndarray of bool, shape (F,)
    """
    if isinstance(frf, FirModel):
        return frf.frf(freqs), np.ones(freqs.size, bool)
    if not isinstance(frf, Frf):
        raise ParameterError("frf must be a dfid.Frf or a dfid.FirModel")
    H = np.empty((freqs.size, *frf.H.shape[1:]), complex)
    for i in range(H.shape[1]):
        for j in range(H.shape[2]):
            src = frf.H[:, i, j]
            H[:, i, j] = np.interp(freqs, frf.freqs, src.real) + 1j * np.interp(
                freqs, frf.freqs, src.imag
            )
    coh = np.stack([np.interp(freqs, frf.freqs, c) for c in frf.coherence.T], axis=1)
    return H, (coh >= coherence_min).all(axis=1) & (freqs <= frf.freqs[-1])


def record_inverse(
    frf: Frf | FirModel,
    target: object,
    fs: float,
    *,
    band: tuple[float, float] | None = None,
    rule: str = "gcv",
    rcond: float = 1e-3,
    ridge: float | None = None,
    coherence_min: float = 0.75,
    output_weights: str | np.ndarray | None = "target",
) -> tuple[LineInverse, np.ndarray]:
    """:func:`line_inverse` of ``frf`` on the DFT lines of ``target``'s record, within
    ``band`` and where the response is trusted, in output space weighted by
    ``output_weights`` (so channels in different units count alike; see
    :func:`dfid.scaling.output_weights`) and with each input scaled to unit RMS gain
    (so actuators in different units count alike). The inverse returned maps the
    unweighted error spectrum to a drive spectrum.

    Parameters
    ----------
    frf : Frf or FirModel
    target : array_like, shape (samples, n_outputs)
    fs : float
        Hz.
    band : (float, float), optional
        Hz: lines outside get no drive.
    rule : {"gcv", "truncate", "tikhonov", "lcurve"}
        See :func:`line_inverse`; GCV and the L-curve choose the ridge on the target's
        spectrum.
    rcond : float
        For ``"truncate"``.
    ridge : float, optional
        For ``"tikhonov"``.
    coherence_min : float
        For an estimate (see :func:`response_on_lines`).
    output_weights : {"target", None} or array_like

    Returns
    -------
    LineInverse
    weights : ndarray, shape (n_outputs,)
    """

    d = as_signal(target, "target")
    fs = positive_float(fs, "fs")
    freqs = np.fft.rfftfreq(d.shape[0], 1.0 / fs)
    H, ok = response_on_lines(frf, freqs, coherence_min)
    if H.shape[1] != d.shape[1]:
        raise ParameterError(f"the FRF has {H.shape[1]} outputs but the target has {d.shape[1]}")
    if band is not None:
        lo, hi = band
        if not 0 <= lo < hi:
            raise ParameterError(f"band must be increasing and ≥ 0 Hz, got {band}")
        ok &= (freqs >= lo) & (freqs <= hi)
    w = weights_of(d, output_weights)
    rhs = np.fft.rfft(d * w, axis=0) if rule in ("gcv", "lcurve") else None
    inv = weighted_inverse(H, w, ok, rule=rule, rcond=rcond, ridge=ridge, rhs=rhs)
    return inv, w


def weighted_inverse(
    H: np.ndarray, w: np.ndarray, ok: np.ndarray | None = None, **options
) -> LineInverse:
    """:func:`line_inverse` of ``H`` in output space weighted by ``w`` and with each input
    scaled to unit RMS gain over the lines ``ok``, so that the singular values (and λ)
    compare outputs and actuators alike whatever their units (a force in N beside a
    displacement in m). The inverse returned maps the unweighted error spectrum to a drive
    spectrum.

    Parameters
    ----------
    H : ndarray, shape (F, n_outputs, n_inputs), complex
    w : ndarray, shape (n_outputs,)
    ok : ndarray of bool, shape (F,), optional
        The lines to invert (default all).
    **options
        :func:`line_inverse`'s (``rule``, ``ridge``, ``rcond``, ``rhs``).
    """
    ok = np.ones(H.shape[0], bool) if ok is None else ok
    weighted = H * w[None, :, None]
    gains = np.sqrt(np.mean(np.abs(weighted[ok]) ** 2, axis=(0, 1))) if ok.any() else None
    scale = (
        np.where(gains > 0, 1.0 / np.where(gains > 0, gains, 1.0), 1.0)
        if gains is not None
        else np.ones(H.shape[2])
    )
    inv = line_inverse(weighted * scale[None, None, :], valid=ok, **options)
    pinv = scale[None, :, None] * inv.pinv * w[None, None, :]
    return LineInverse(pinv, inv.ridge, inv.kept)


def initial_drive(
    frf: Frf | FirModel,
    target: object,
    fs: float,
    **options,
) -> np.ndarray:
    """The frequency-domain first drive ``IDFT(Ĝ⁺ DFT(d))``: the full inverse step from a
    zero drive (the thesis's initial estimate; what a TWR controller plays first), with
    :func:`record_inverse`'s band and regularization rule.

    Parameters
    ----------
    frf : Frf or FirModel
    target : array_like, shape (samples, n_outputs)
    fs : float
        Hz.
    **options
        :func:`record_inverse`'s (``band``, ``rule``, ``ridge``...).

    Returns
    -------
    ndarray, shape (samples, n_inputs)
    """
    d = as_signal(target, "target")
    inv, _ = record_inverse(frf, d, fs, **options)
    spectrum = np.einsum("fmn,fn->fm", inv.pinv, np.fft.rfft(d, axis=0))
    return np.fft.irfft(spectrum, n=d.shape[0], axis=0)
