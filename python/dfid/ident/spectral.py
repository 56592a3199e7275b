"""Frequency response estimates H1, H2 and Hv with coherence (thesis 2.2.2)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from .._arrays import (
    positive_float,
    positive_int,
)
from .._lazy import lazy
from ..exceptions import ParameterError, ShapeError
from ..models import Frf
from .lstsq import _pair

if TYPE_CHECKING:
    import scipy.signal
else:
    scipy = lazy("scipy")


def _spectra(
    u: np.ndarray,
    y: np.ndarray,
    nperseg: int,
    noverlap: int,
    window: np.ndarray,
    detrend: bool,
    full_syy: bool = False,
):
    """Averaged auto and cross spectra over Welch segments (common scale, which cancels);
    with ``full_syy`` the outputs' whole cross-spectral matrix as a fourth."""
    step = nperseg - noverlap
    starts = range(0, u.shape[0] - nperseg + 1, step)

    def segment(a: np.ndarray, s: int) -> np.ndarray:
        seg = a[s : s + nperseg]
        if detrend:
            seg = seg - seg.mean(axis=0)
        return np.fft.rfft(window[:, None] * seg, axis=0)

    U = np.stack([segment(u, s) for s in starts])
    Y = np.stack([segment(y, s) for s in starts])
    # Suu[f, i, j] = E[U_i U_j*], Syu[f, n, m] = E[Y_n U_m*], Syy[f, n] = E[|Y_n|²].
    Suu = np.einsum("sfi,sfj->fij", U, U.conj()) / len(starts)
    Syu = np.einsum("sfn,sfm->fnm", Y, U.conj()) / len(starts)
    Syy = np.einsum("sfn,sfn->fn", Y, Y.conj()).real / len(starts)
    if not full_syy:
        return Suu, Syu, Syy, None
    return Suu, Syu, Syy, np.einsum("sfn,sfk->fnk", Y, Y.conj()) / len(starts)


ESTIMATORS = ("h1", "h2", "hv")


def _estimate(estimator: str, Suu, Syu, Syy, Syy_full) -> np.ndarray:
    """``H (F, n, m)`` of one record from its spectra (see :func:`frf`)."""
    if estimator == "h1":
        try:
            # H Suu = Syu  ⇔  Suuᵀ Hᵀ = Syuᵀ
            return np.linalg.solve(Suu.transpose(0, 2, 1), Syu.transpose(0, 2, 1)).transpose(
                0, 2, 1
            )
        except np.linalg.LinAlgError:
            raise ShapeError(
                "the input cross-spectral matrix is singular: the drives are not independent "
                "(or are zero) at some frequency"
            ) from None
    if estimator == "h2":
        # Syy = H Suy with Suy = Syuᴴ (m × n): H = Syy Suy⁺, exact for noise on the inputs.
        return np.einsum("fnk,fkm->fnm", Syy_full, np.linalg.pinv(Syu.conj().transpose(0, 2, 1)))
    # Hv: per output, the eigenvector of [[Suu, E[u yᵢ*]], [E[yᵢ uᴴ], E|yᵢ|²]] with the
    # smallest eigenvalue is ∝ [-hᵢᴴ; 1] (total least squares: noise on both sides).
    f, n, m = Syu.shape
    H = np.empty((f, n, m), complex)
    c = np.empty((f, m + 1, m + 1), complex)
    c[:, :m, :m] = Suu
    for i in range(n):
        c[:, m, :m] = Syu[:, i, :]
        c[:, :m, m] = Syu[:, i, :].conj()
        c[:, m, m] = Syy[:, i]
        _, vec = np.linalg.eigh(c)
        v = vec[:, :, 0]
        with np.errstate(invalid="ignore", divide="ignore"):
            H[:, i, :] = -(v[:, :m] / v[:, m : m + 1]).conj()
    return np.nan_to_num(H)


def h1(
    drive: object | Sequence[object],
    response: object | Sequence[object],
    fs: float,
    *,
    nperseg: int | None = None,
    noverlap: int | None = None,
    window: str = "hann",
    detrend: bool = True,
) -> Frf:
    """H1 estimate ``H = S_yu S_uu⁻¹`` (eq 2.3) with ordinary and multiple coherence: unbiased
    for noise on the outputs. :func:`frf` with ``estimator="h1"``.

    Parameters
    ----------
    drive : array_like, shape (samples, n_inputs), or a list of ndarrays, one per record
    response : array_like, shape (samples, n_outputs), or a list of ndarrays
    fs : float
        Hz.
    nperseg, noverlap : int, optional
    window : str
    detrend : bool

    Returns
    -------
    Frf
    """
    return frf(
        drive,
        response,
        fs,
        estimator="h1",
        nperseg=nperseg,
        noverlap=noverlap,
        window=window,
        detrend=detrend,
    )


def frf(
    drive: object | Sequence[object],
    response: object | Sequence[object],
    fs: float,
    *,
    estimator: str = "h1",
    nperseg: int | None = None,
    noverlap: int | None = None,
    window: str = "hann",
    detrend: bool = True,
) -> Frf:
    """Frequency response estimate with ordinary and multiple coherence.

    - ``"h1"``: ``H = S_yu S_uu⁻¹`` (eq 2.3), unbiased for noise on the outputs (where a
      rig's is: sensors), biased low by noise on the inputs;
    - ``"h2"``: ``H = S_yy S_uy⁺`` (``S_uy = S_yuᴴ``), unbiased for noise on the inputs,
      biased high by output noise (on a resonance, where the input is small, it is the
      better estimate); it needs at least as many outputs as inputs;
    - ``"hv"``: per output, the total-least-squares fit (the eigenvector of the smallest
      eigenvalue of the joint input-output spectral matrix), which splits the difference
      when both carry noise of similar relative level.

    On noise-free data all three agree; the coherence is the estimator's independent
    measure of how much of each output the inputs explain (the H1 one).

    Spectra are averaged over Welch segments. Given several records (lists of drive and
    response arrays, one pair per record), each record's estimate is weighted by its
    multiple coherence per output and frequency, and the coherence reported is the mean
    over records (thesis 3.4.1).

    Parameters
    ----------
    drive : array_like, shape (samples, n_inputs), or a list of ndarrays, one per record
    response : array_like, shape (samples, n_outputs), or a list of ndarrays
    fs : float
        Hz.
    estimator : {"h1", "h2", "hv"}
    nperseg : int, optional
        Segment length; default ``min(4096, samples)``.
    noverlap : int, optional
        Default ``nperseg // 2``.
    window : str
        Any scipy window name.
    detrend : bool
        Remove each segment's mean first (scipy's ``detrend="constant"``), so a preload does
        not leak into the lowest lines.

    Returns
    -------
    Frf
    """
    if estimator not in ESTIMATORS:
        raise ParameterError(f"estimator must be one of {', '.join(ESTIMATORS)}, got {estimator!r}")
    fs = positive_float(fs, "fs")
    drives: list[object] = [drive]
    responses: list[object] = [response]
    if isinstance(drive, (list, tuple)) and all(isinstance(d, np.ndarray) for d in drive):
        drives = list(drive)
        responses = list(response) if isinstance(response, (list, tuple)) else [response]
    if len(drives) != len(responses):
        raise ShapeError(f"{len(drives)} drive records but {len(responses)} response records")
    if not drives:
        raise ShapeError("the drive is empty: no record to estimate from")
    pairs = [_pair(d, r) for d, r in zip(drives, responses, strict=True)]
    m, n = pairs[0][0].shape[1], pairs[0][1].shape[1]
    if estimator == "h2" and n < m:
        raise ParameterError(
            f"H2 needs at least as many outputs as inputs, got {n} outputs and {m} inputs"
        )
    for i, (u, y) in enumerate(pairs):
        if u.shape[1] != m or y.shape[1] != n:
            raise ShapeError(
                f"record {i} has {u.shape[1]} inputs and {y.shape[1]} outputs, "
                f"record 0 has {m} and {n}"
            )
    shortest = min(u.shape[0] for u, _ in pairs)
    nperseg = min(4096, shortest) if nperseg is None else positive_int(nperseg, "nperseg")
    if nperseg > shortest:
        raise ParameterError(f"nperseg = {nperseg} exceeds the shortest record ({shortest})")
    noverlap = nperseg // 2 if noverlap is None else int(noverlap)
    if not 0 <= noverlap < nperseg:
        raise ParameterError(f"noverlap must be in [0, nperseg), got {noverlap}")
    win = scipy.signal.get_window(window, nperseg)
    freqs = np.fft.rfftfreq(nperseg, 1.0 / fs)
    num = np.zeros((freqs.size, n, m), complex)
    weight = np.zeros((freqs.size, n))
    coh_sum = np.zeros((freqs.size, n))
    ord_sum = np.zeros((freqs.size, n, m))
    for u, y in pairs:
        Suu, Syu, Syy, Syy_full = _spectra(
            u, y, nperseg, noverlap, win, detrend, full_syy=estimator == "h2"
        )
        H1 = _estimate("h1", Suu, Syu, Syy, None)
        H = H1 if estimator == "h1" else _estimate(estimator, Suu, Syu, Syy, Syy_full)
        explained = np.einsum("fnm,fnm->fn", H1, Syu.conj()).real
        with np.errstate(invalid="ignore", divide="ignore"):
            coh = np.where(Syy > 0, explained / Syy, 0.0)
            auto = np.einsum("fmm->fm", Suu).real
            ordinary = np.abs(Syu) ** 2 / (Syy[:, :, None] * auto[:, None, :])
        coh = np.clip(coh, 0.0, 1.0)
        ordinary = np.clip(np.nan_to_num(ordinary), 0.0, 1.0)
        num += coh[:, :, None] * H
        weight += coh
        coh_sum += coh
        ord_sum += ordinary
    with np.errstate(invalid="ignore", divide="ignore"):
        H = np.where(weight[:, :, None] > 0, num / weight[:, :, None], 0.0)
    return Frf(freqs, H, coh_sum / len(pairs), ord_sum / len(pairs))
