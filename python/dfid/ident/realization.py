"""Models from models: state-space realizations by ERA (App. C.2), and transfer functions
fitted to a frequency response (scipy has no ``invfreqz``)."""

from __future__ import annotations

import numpy as np

from .. import killable
from .._arrays import (
    as_float_array,
    check_memory,
    positive_float,
    positive_int,
    whole,
)
from ..exceptions import ParameterError, ShapeError
from ..models import FirModel, Frf, StateSpace, TransferFunction


def era(
    markov: FirModel | object,
    *,
    fs: float | None = None,
    order: int | None = None,
    tol: float = 1e-8,
    rows: int | None = None,
    cols: int | None = None,
) -> StateSpace:
    """Minimal realization by the eigensystem realization algorithm (App. C.2).

    Parameters
    ----------
    markov : FirModel or array_like, shape (n_outputs, n_inputs, L)
        Markov parameters ``Y_0 = D, Y_1 = CB, ...``: an FIR model's taps are exactly these.
    fs : float, optional
        Hz; taken from the model when ``markov`` is a FirModel.
    order : int, optional
        Number of states. Default: those with singular value above ``tol`` times the largest.
    tol : float
        Relative singular-value threshold, in (0, 1).
    rows, cols : int, optional
        Block rows and columns of the Hankel matrix (``rows + cols ≤ L - 1``); default
        ``min((L - 1) // 2, 200)`` each.

    Returns
    -------
    StateSpace
    """
    if isinstance(markov, FirModel):
        fs = markov.fs if fs is None else fs
        y = markov.taps
    else:
        y = as_float_array(markov, "markov", 3)
    if fs is None:
        raise ParameterError("fs is needed when markov is an array")
    fs = positive_float(fs, "fs")
    length = y.shape[2]
    if length < 3:
        raise ShapeError(f"ERA needs at least 3 Markov parameters, got {length}")
    default = min((length - 1) // 2, 200)
    rows = default if rows is None else positive_int(rows, "rows")
    cols = default if cols is None else positive_int(cols, "cols")
    n_out, n_in = y.shape[0], y.shape[1]
    check_memory(
        3 * 8 * (rows * n_out) * (cols * n_in),
        f"ERA's Hankel matrix of {rows} x {cols} blocks of {n_out} x {n_in}",
    )
    if order is not None:
        order = positive_int(order, "order")
        most = min(rows * n_out, cols * n_in)
        if order > most:
            raise ParameterError(
                f"order {order} is above the Hankel matrix's rank, at most {most} "
                f"({rows} x {cols} blocks of {n_out} x {n_in})"
            )
    tol = positive_float(tol, "tol")
    h_rows, h_cols = rows * n_out, cols * n_in
    A, B, C, D, sv = killable.call(
        "era_realize", y, rows, cols, order, tol, work=h_rows * h_cols * min(h_rows, h_cols)
    )
    return StateSpace(A, B, C, D, fs, sv)


def fit_tf(
    response: Frf | FirModel,
    zeros: int,
    poles: int,
    *,
    fmax: float | None = None,
    coherence_min: float = 0.0,
    iterations: int = 20,
) -> TransferFunction:
    """Fit ``B(z⁻¹)/A(z⁻¹)`` to a SISO frequency response by Sanathanan-Koerner iterations.

    Each iteration solves the linearised (Levy) least-squares problem ``min Σ |B - H A|² /
    |A_prev|²`` over the fitted lines, so the weighting converges to the true output error.
    Unstable poles are reflected inside the unit circle (same magnitude response).

    Parameters
    ----------
    response : Frf or FirModel
        One input, one output.
    zeros, poles : int
        Orders of B and A (``len(b) = zeros + 1``, ``len(a) = poles + 1``).
    fmax : float, optional
        Fit lines up to this frequency (Hz); default Nyquist.
    coherence_min : float
        With an Frf, fit only lines whose coherence exceeds this.
    iterations : int
        SK iterations (1 is Levy's method).

    Returns
    -------
    TransferFunction
    """
    if isinstance(response, FirModel):
        if response.taps.shape[:2] != (1, 1):
            raise ShapeError("fit_tf fits one path: give a SISO model")
        fs = response.fs
        freqs = np.linspace(0.0, fs / 2, 4097)
        H = response.frf(freqs)[:, 0, 0]
        ok = np.ones(freqs.size, bool)
    elif isinstance(response, Frf):
        if response.H.shape[1:] != (1, 1):
            raise ShapeError("fit_tf fits one path: give a SISO FRF")
        freqs, H = response.freqs, response.H[:, 0, 0]
        fs = 2 * freqs[-1]
        # The DC line of a detrended estimate is meaningless: leave it out.
        ok = (response.coherence[:, 0] > coherence_min) & (freqs > 0)
    else:
        raise ParameterError("response must be a dfid.Frf or a dfid.FirModel")
    nb, na = whole(zeros, "zeros"), positive_int(poles, "poles")
    if fmax is not None:
        ok &= freqs <= positive_float(fmax, "fmax")
    if ok.sum() < nb + na + 1:
        raise ParameterError(f"{ok.sum()} lines cannot fit {nb + na + 1} coefficients")
    w, h = 2 * np.pi * freqs[ok] / fs, H[ok]
    zb = np.exp(-1j * np.outer(w, np.arange(nb + 1)))  # e^{-jωk}, k = 0..nb
    za = np.exp(-1j * np.outer(w, np.arange(1, na + 1)))  # k = 1..na
    a = np.r_[1.0, np.zeros(na)]
    for _ in range(positive_int(iterations, "iterations")):
        weight = 1.0 / np.abs(np.exp(-1j * np.outer(w, np.arange(na + 1))) @ a)
        # B - H (1 + Σ a_k z^-k) = H  →  [zb, -H za] [b; a_1..] = H
        M = np.hstack([zb, -h[:, None] * za]) * weight[:, None]
        rhs = h * weight
        sol, *_ = np.linalg.lstsq(
            np.vstack([M.real, M.imag]), np.r_[rhs.real, rhs.imag], rcond=None
        )
        b, a = sol[: nb + 1], np.r_[1.0, sol[nb + 1 :]]
    b, a = _cancel_unresolved_pairs(b, a, resolution=float(w.min()))
    p = np.roots(a)
    if np.any(np.abs(p) >= 1):
        # Reflect unstable poles; scale so the magnitude response is unchanged.
        gain = np.prod(np.abs(p[np.abs(p) >= 1]))
        p = np.where(np.abs(p) >= 1, 1 / p.conj(), p)
        a = np.real(np.poly(p))
        b = b / gain
    return TransferFunction(np.asarray(b, float), np.asarray(a, float), fs)


def _cancel_unresolved_pairs(
    b: np.ndarray, a: np.ndarray, resolution: float
) -> tuple[np.ndarray, np.ndarray]:
    """Drop pole-zero pairs closer together than the fit's lowest line can tell apart.

    An order higher than the data need leaves such a pair (the thesis's 3/3 fit of the
    linear bench puts a pole at 0.99999 beside a zero at 0.99997). Its factor is 1 on every
    fitted line but not below them: at DC it scaled the gain by 3, which the ZMETC inverse
    then carried into the first drive. Distance and ``resolution`` (the lowest fitted line's
    angle) are in the z-plane; a pair is unresolved when it is under half that apart.
    """
    delay = int(np.flatnonzero(b)[0]) if np.any(b) else 0
    zeros, poles = list(np.roots(b[delay:])), list(np.roots(a))
    kept_poles = []
    for p in poles:
        j = int(np.argmin([abs(p - z) for z in zeros])) if zeros else -1
        # A real pole cancels a real zero, a complex one a complex zero (its conjugate
        # cancels the conjugate), so that both polynomials stay real.
        if (
            j >= 0
            and abs(p - zeros[j]) < 0.5 * resolution
            and (p.imag == 0) == (zeros[j].imag == 0)
        ):
            zeros.pop(j)
        else:
            kept_poles.append(p)
    if len(kept_poles) == len(poles):
        return b, a
    lead = b[delay]
    b_new = np.r_[np.zeros(delay), lead * np.real(np.poly(zeros))]
    return b_new, np.real(np.poly(kept_poles))
