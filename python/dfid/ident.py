"""System identification: FIR models by LMS (thesis 2.2.3) or least squares, H1, H2 and Hv
frequency response estimates with coherence (2.2.2), the rig's noise floor, state-space
realizations by ERA (App. C.2), and transfer functions fitted to a frequency response (scipy
has no ``invfreqz``)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from . import _core, killable, threads
from ._arrays import (
    as_float_array,
    as_signal,
    check_memory,
    positive_float,
    positive_int,
    same_length,
    warn_user,
    whole,
)
from ._lazy import lazy
from .convolution import correlations
from .exceptions import ParameterError, ShapeError, SingularError
from .models import FirModel, Frf, StateSpace, TransferFunction

if TYPE_CHECKING:
    import scipy.signal
else:
    scipy = lazy("scipy")

__all__ = [
    "ESTIMATORS",
    "RIDGES",
    "dead_band_excess",
    "era",
    "fit_tf",
    "frf",
    "h1",
    "lms",
    "LmsFitWarning",
    "NoiseFitWarning",
    "NoiseFloor",
    "UncoveredTargetWarning",
    "WeakDriveWarning",
    "noise_floor",
    "uncovered",
    "lstsq",
    "noise_fit",
    "select_ridge",
]


#: ``ident.lms``'s default step, as a fraction of its bound.
LMS_SAFETY = 0.1
#: ``ident.lms``'s default regularizer of the normalized step, relative to the drive's mean
#: window energy.
LMS_EPS = 1.0
#: ``ident.lms(check=True)`` compares with least squares up to this many input taps ``M Q``.
CHECK_INPUT_TAPS = 4000
#: How much worse than least squares (dB of error energy) an LMS model may predict its record.
CHECK_DB = 10.0


def _pair(drive: object, response: object) -> tuple[np.ndarray, np.ndarray]:
    u = as_signal(drive, "drive")
    y = as_signal(response, "response")
    same_length(u, y, "drive", "response")
    return u, y


def lms(
    drive: object,
    response: object,
    taps: int,
    *,
    fs: float,
    mu: float | None = None,
    safety: float = LMS_SAFETY,
    normalized: bool = True,
    eps: float = LMS_EPS,
    leakage: float = 0.0,
    passes: int = 1,
    score_passes: bool = True,
    initial: FirModel | None = None,
    progress: bool = False,
    check: bool = True,
) -> FirModel:
    """Identify an FIR bank by LMS (thesis eq 2.25), SISO or MIMO.

    Each output is an adaptive linear combiner over the ``taps``-long windows of every
    input; the weights start at zero and move by ``2 μ e[k] x[k]`` per sample (plain), or by
    ``2 μ e[k] x[k] / (eps E + ‖x[k]‖²)`` (normalized, with ``E = Q Σ_m mean(u_m²)`` the
    drive's mean window energy), shrunk by ``1 - 2 μ leakage`` (leaky).

    The defaults (normalized, ``safety`` 0.1, ``eps`` 1) were chosen on the worst case of
    random SISO cases (the four spring benches; drives about 0, -3.5 and -5 kN at 1.7 and
    3 kN RMS, tapered from zero; no noise to 20 dB SNR), against the thesis's plain LMS at
    0.1 of the eq 2.28 bound with the same passes, on a held-out drive
    (``benches/python/acceptance.py --suite lms``, 40 cases): never a divergence; better
    by 2-4 dB in the median after 1, 5 and 20 passes; on every case without noise or at
    60 dB SNR no worse by more than 0.2 dB; at 40 and 30 dB SNR at most 2.4 dB worse (one
    case). With the textbook regularizer (an absolute ``eps`` of 1e-12), a drive tapered
    in from zero divides the measurement noise of its first samples by ``‖x‖² ≈ 0``: the
    weights were thrown 50-85 dB off on the noisy cases.

    Parameters
    ----------
    drive : array_like, shape (samples, n_inputs)
    response : array_like, shape (samples, n_outputs)
    taps : int
        FIR length Q.
    fs : float
        Sample rate in Hz, kept on the model.
    mu : float, optional
        The step. Default: ``safety`` itself for normalized LMS (stable for ``0 < μ < 1``
        whatever the drive), ``safety`` times the eq 2.28 bound ``1 / (Q Σ_m power_m)`` for
        plain LMS.
    safety : float
        Fraction of the bound used when ``mu`` is not given, in (0, 1]. A smaller step
        converges more slowly but leaves less of the measurement noise and of the rig's
        nonlinearity in the weights.
    normalized : bool
        The normalized step (the default). The thesis's plain LMS (``False``) is bounded by
        eq 2.28 in the mean only: on a band-limited drive, whose delayed samples are strongly
        correlated, it can diverge at any fixed fraction of that bound (a 1-20 Hz drive does
        at 0.25).
    eps : float
        Regularizer of the normalized step, relative to the drive's mean window energy
        ``E``. At 1 the step is ``μ / E`` where the drive runs at its mean level and at most
        ``2 μ / E`` where it is quiet (a taper, a pause), so the noise measured there cannot
        throw the weights; 0 is the textbook normalized step.
    leakage : float
        γ ≥ 0.
    passes : int
        Passes over the record; weights carry over. More passes refine a short record.
    score_passes : bool
        Score the frozen model after every pass (``nee_history``); costs one filtering of the
        record per pass. The a-priori NEE (``prior_nee_history``) is always kept.
    initial : FirModel, optional
        Start the weights from this model's taps (same shape) instead of zero.
    progress : bool
        A progress bar over the passes on stderr (on a terminal). The passes then run one
        call each, which gives the same taps bit for bit.
    check : bool
        Compare the model with the least-squares fit of the same record
        (:func:`lstsq`, the best FIR on it) and warn when it predicts the record far worse.
        Costs one least-squares fit, about one pass; skipped above
        ``CHECK_INPUT_TAPS`` input taps ``M Q``, where that fit's normal matrix grows large.

    Returns
    -------
    FirModel
        With ``nee_history`` and ``prior_nee_history``, each ``(passes, n_outputs)``.

    Raises
    ------
    DivergenceError
        If the step is too large and the weights blow up.

    Warns
    -----
    LmsFitWarning
        With ``check``: on some output the model's error on its own record is more than
        ``CHECK_DB`` (10 dB) above the least-squares fit's and above -20 dB NEE.
    """
    u, y = _pair(drive, response)
    taps = positive_int(taps, "taps")
    check_memory(
        4 * 8 * taps * u.shape[1] * y.shape[1],
        f"an LMS bank of {y.shape[1]} x {u.shape[1]} x {taps} taps",
    )
    passes = positive_int(passes, "passes")
    check_memory(3 * 8 * passes * y.shape[1], f"NEE histories of {passes} passes")
    fs = positive_float(fs, "fs")
    leakage = positive_float(leakage, "leakage", allow_zero=True)
    eps = positive_float(eps, "eps", allow_zero=True)
    bound = _core.lms_step_bound(u, taps)  # 1 / (Q Σ_m power_m); refuses an all-zero drive
    if mu is None:
        safety = positive_float(safety, "safety")
        if safety > 1:
            raise ParameterError(f"safety must be in (0, 1], got {safety}")
        mu = safety if normalized else safety * bound
    mu = positive_float(mu, "mu")
    model = _lms(
        u,
        y,
        taps,
        fs,
        mu,
        normalized,
        eps / bound,
        leakage,
        passes,
        score_passes,
        initial,
        progress,
    )
    if check and u.shape[1] * taps <= CHECK_INPUT_TAPS:
        _check_lms(model, u, y)
    return model


class LmsFitWarning(UserWarning):
    """An LMS model predicts its own identification record far worse than the least-squares
    fit of the same record: the step was too large for the noise, or the passes too few."""


def _check_lms(model: FirModel, u: np.ndarray, y: np.ndarray) -> None:
    """Warn (:class:`LmsFitWarning`) where ``model`` predicts ``y`` far worse than the
    least-squares FIR of the same record."""
    if model.n_taps > u.shape[0]:
        return
    try:
        best_fit = FirModel(lstsq_taps(u, y, model.n_taps, 0.0), model.fs)
    except SingularError:  # a drive that does not determine the taps: nothing to compare
        return
    with np.errstate(divide="ignore"):
        own = 10 * np.log10(model.nee(u, y))
        best = 10 * np.log10(best_fit.nee(u, y))
    bad = (own > best + CHECK_DB) & (own > -20.0)
    if bad.any():
        i = int(np.argmax(np.where(bad, own - best, -np.inf)))
        warn_user(
            f"the LMS model predicts its own record at {own[i]:.1f} dB NEE on output {i}, "
            f"{own[i] - best[i]:.0f} dB worse than the least-squares fit of the same record "
            f"({best[i]:.1f} dB): use more passes, a smaller safety, or ident.lstsq",
            LmsFitWarning,
        )


def _lms(
    u: np.ndarray,
    y: np.ndarray,
    taps: int,
    fs: float,
    mu: float,
    normalized: bool,
    eps: float,
    leakage: float,
    passes: int,
    score_passes: bool,
    initial: FirModel | None,
    progress: bool,
) -> FirModel:
    """:func:`lms` on checked arguments (``eps`` absolute)."""
    w: np.ndarray | None = None
    if initial is not None:
        w = np.ascontiguousarray(initial.taps)
        if w.shape != (y.shape[1], u.shape[1], taps):
            raise ShapeError(f"initial has taps {w.shape}, not {(y.shape[1], u.shape[1], taps)}")
    args = (u, y, taps, mu, bool(normalized), eps, leakage)
    if not progress:
        w, prior, frozen = _core.lms_identify(*args, passes, bool(score_passes), w)
        return FirModel(w, fs, frozen, prior)
    from .progress import ProgressBar

    bar = ProgressBar(passes, "LMS pass")
    priors: list[np.ndarray] = []
    frozens: list[np.ndarray] = []
    for p in range(passes):
        weights, prior, frozen = _core.lms_identify(*args, 1, bool(score_passes), w)
        w = weights
        priors.append(prior)
        if frozen is not None:
            frozens.append(frozen)
        bar.update(p + 1, f"a-priori NEE {10 * np.log10(prior.max()):7.2f} dB")
    bar.close()
    return FirModel(weights, fs, np.vstack(frozens) if frozens else None, np.vstack(priors))


def lstsq(
    drive: object, response: object, taps: int, *, fs: float, ridge: float | str = 0.0
) -> FirModel:
    """Least-squares FIR fit: the taps that minimise the output error over the whole record
    (inputs zero before the first sample), from the exact normal equations.

    The lagged correlations are accumulated by FFT blocks (:func:`dfid.convolution.correlations`,
    linear in the record length), the ``(M Q)²`` normal matrix is assembled from them in Rust
    and factored once, in place, for every output. The cost is about ``(M + N) M`` block
    products over the record plus ``(M Q)³ / 3`` flops for the factorization; the memory is
    the normal matrix, ``8 (M Q)²`` bytes.

    Parameters
    ----------
    drive : array_like, shape (samples, n_inputs)
    response : array_like, shape (samples, n_outputs)
    taps : int
    fs : float
    ridge : float or "auto"
        Tikhonov term, relative to the mean input energy, for drives that do not excite
        every direction (0: none). ``"auto"``: the smallest of :data:`RIDGES` whose model
        does not fit noise where the drive had no energy (:func:`select_ridge`).

    Returns
    -------
    FirModel

    Raises
    ------
    SingularError
        If the drive does not determine the taps and ``ridge`` is 0.

    Warns
    -----
    NoiseFitWarning
        The model's largest gain lies where the drive had no energy (see
        :func:`noise_fit`).
    """
    u, y = _pair(drive, response)
    taps = positive_int(taps, "taps")
    fs = positive_float(fs, "fs")
    if isinstance(ridge, str):
        if ridge != "auto":
            raise ParameterError(f'ridge must be a number ≥ 0 or "auto", got {ridge!r}')
        return select_ridge(u, y, taps, fs=fs)[1]
    ridge = positive_float(ridge, "ridge", allow_zero=True)
    sums = lagged(u, y, taps)
    model = FirModel(fit_lagged(sums, ridge), fs)
    found = noise_fit(model, u)
    if found is not None:
        excess, where = found
        better, _ = _smallest_clean_ridge(sums, u, fs, [r for r in RIDGES if r > ridge])
        hint = (
            f'ridge="auto" chooses {better:g} here ([model] ridge in a campaign)'
            if better is not None
            else "a drive that covers the band fits less noise"
        )
        warn_user(
            f"the model's largest gain, {excess:.0f} dB above its peak where the drive had "
            f"energy, lies at {where:.0f} Hz, where the drive had none (below -60 dB): it "
            "fits noise (or what too few taps leave over) there, not the rig, and an "
            f"inverse of it drives the rig there; {hint}",
            NoiseFitWarning,
        )
    return model


#: A campaign's least-squares ridge (``[model] ridge``): chosen from the record, since a
#: campaign's rig may be noisy (see :func:`select_ridge`: on the quarter car at 50 dB SNR
#: the bench's 1e-9 left Newton ILC at -11 and -18 dB, "auto" reached -41 and -43).
CAMPAIGN_RIDGE = "auto"

#: The ridges ``lstsq(ridge="auto")`` tries, smallest first, relative to the mean input
#: energy.
RIDGES = (1e-9, 1e-8, 1e-7, 1e-6, 1e-5, 1e-4, 1e-3, 1e-2)


def select_ridge(
    drive: object, response: object, taps: int, *, fs: float
) -> tuple[float, FirModel]:
    """The smallest of :data:`RIDGES` whose least-squares model's gain, where the drive had
    no energy (below -60 dB of its peak PSD), stays below its largest gain where it had:
    there the record says nothing of the rig, and a larger gain is noise (or a nonlinear
    rig's distortion) fitted, which an inverse of the model would drive the rig with.

    On the quarter car at 50 dB SNR the bench's 1e-9 left that gain 24 dB above the band's
    and Newton ILC stalled at -11 and -18 dB on two lap targets; 1e-7 (4.6 dB above) at -36
    and -38 dB; 1e-6, the choice here (1.8 dB below), -41 and -43 dB in 3 runs. A noise-free
    linear bench keeps 1e-9. Costs one factorization of the ``(M Q)²`` normal matrix per
    ridge tried, 3 or 4 of them (a bisection).

    Parameters
    ----------
    drive : array_like, shape (samples, n_inputs)
    response : array_like, shape (samples, n_outputs)
    taps : int
    fs : float

    Returns
    -------
    ridge : float
        The largest of :data:`RIDGES` when none passes.
    model : FirModel
        Its fit.
    """
    u, y = _pair(drive, response)
    taps = positive_int(taps, "taps")
    fs = positive_float(fs, "fs")
    sums = lagged(u, y, taps)
    ridge, model = _smallest_clean_ridge(sums, u, fs, RIDGES)
    if ridge is None or model is None:
        ridge = RIDGES[-1]
        model = FirModel(fit_lagged(sums, ridge), fs)
    return float(ridge), model


def _smallest_clean_ridge(
    sums: tuple[np.ndarray, np.ndarray, np.ndarray],
    u: np.ndarray,
    fs: float,
    ridges: Sequence[float],
) -> tuple[float | None, FirModel | None]:
    """The smallest of ``ridges`` (ascending) whose fit to ``sums`` has no dead-band gain
    above its live-band peak, and that fit; (None, None) if none. A larger ridge only
    lowers the dead band's gain, so the search bisects: 3-4 fits of the 8 ridges."""
    lo, hi = 0, len(ridges)  # every ridge below lo fails; ridges[hi] passes (hi < len)
    found: tuple[float | None, FirModel | None] = (None, None)
    while lo < hi:
        mid = (lo + hi) // 2
        try:
            model = FirModel(fit_lagged(sums, ridges[mid]), fs)
        except SingularError:
            lo = mid + 1
            continue
        excess = dead_band_excess(model, u)
        if excess is None or excess[0] <= 0:
            found, hi = (ridges[mid], model), mid
        else:
            lo = mid + 1
    return found


class NoiseFitWarning(UserWarning):
    """An identified model's gain is largest where the drive did not excite the rig: it fits
    measurement noise there, or the tail of a response longer than its taps."""


def noise_fit(
    model: FirModel, drive: np.ndarray, floor_db: float = -60.0
) -> tuple[float, float] | None:
    """Whether ``model`` fits noise: its largest gain (largest singular value per line)
    lies where ``drive``'s PSD is below ``floor_db`` of its peak, and exceeds its largest
    gain where the drive had energy by more than 10 dB.

    Measured on the mild cubic bench with its white-pink drive and a 1000-tap least-squares
    fit: the out-of-band peak over the in-band peak is 0 dB without noise and at 60 dB SNR,
    12 dB at 40 dB SNR and 14 dB at 30 dB.

    Parameters
    ----------
    model : FirModel
    drive : ndarray, shape (samples, n_inputs)
        The identification drive.
    floor_db : float

    Returns
    -------
    (float, float) or None
        The excess in dB and the frequency (Hz) of the out-of-band peak, or None.
    """
    found = dead_band_excess(model, drive, floor_db)
    return found if found is not None and found[0] > 10 else None


def dead_band_excess(
    model: FirModel, drive: np.ndarray, floor_db: float = -60.0
) -> tuple[float, float] | None:
    """How far (dB) ``model``'s largest gain where ``drive``'s PSD is below ``floor_db`` of
    its peak lies above its largest gain where it is not, and at what frequency (Hz); None
    when the drive covers every line or none.

    Parameters
    ----------
    model : FirModel
    drive : ndarray, shape (samples, n_inputs)
    floor_db : float
    """
    from .metrics import welch
    from .operator import symbol

    size = max(4096, 1 << int(np.ceil(np.log2(4 * model.n_taps))))
    g = symbol(model.taps, size)
    gain = np.linalg.svd(g, compute_uv=False)[:, 0] ** 2  # the largest per line
    freqs = np.arange(gain.size) * model.fs / size
    f, p = welch(drive, model.fs, min(4096, drive.shape[0]))
    level = np.interp(freqs, f, p.max(axis=1))
    dead = level < 10 ** (floor_db / 10) * level.max()
    if not dead.any() or dead.all():
        return None
    excess = 10 * np.log10(max(gain[dead].max(), 1e-300) / max(gain[~dead].max(), 1e-300))
    return float(excess), float(freqs[dead][np.argmax(gain[dead])])


def lstsq_taps(
    u: np.ndarray, y: np.ndarray, taps: int, ridge: float, *, silent: bool = False
) -> np.ndarray:
    """The taps ``(N, M, Q)`` of :func:`lstsq` for checked ``(K, M)`` and ``(K, N)`` arrays
    (``silent``: see :func:`fit_lagged`)."""
    return fit_lagged(lagged(u, y, taps), ridge, silent=silent)


def lagged(u: np.ndarray, y: np.ndarray, taps: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """What :func:`fit_lagged` needs of the records: the drive's and the response's lagged
    correlations with the drive, ``(taps, M, M)`` and ``(taps, N, M)``, and the drive's last
    ``taps - 1`` samples. A few megabytes whatever the records' length: a caller may drop
    the records before the (large) solve."""
    if taps > u.shape[0]:
        raise ShapeError(
            f"{taps} taps cannot be fitted from {u.shape[0]} samples; "
            "record more data or use fewer taps"
        )
    m = u.shape[1]
    check_memory(
        8 * ((m * taps) ** 2 + 4 * (m + y.shape[1]) * m * taps),
        f"a least-squares fit of {m} inputs x {taps} taps (its {m * taps}-square normal matrix)",
    )
    corr = correlations((u, y), u, taps)
    cxx = np.ascontiguousarray(corr[:, :m])
    cdx = np.ascontiguousarray(corr[:, m:])
    tail = u[u.shape[0] - (taps - 1) :].copy()  # not a view that keeps the record alive
    return cxx, cdx, tail


def fit_lagged(
    sums: tuple[np.ndarray, np.ndarray, np.ndarray], ridge: float, *, silent: bool = False
) -> np.ndarray:
    """The least-squares taps ``(N, M, Q)`` from :func:`lagged`'s sums (ridge relative to
    each drive channel's energy), factored on the cores (the taps do not depend on how
    many). With ``silent``, a drive channel that is zero throughout gets zero taps (a fit
    to run-to-run changes, where a channel may not have moved) instead of the
    :class:`~dfid.exceptions.SingularError` an identification gives."""
    cxx, cdx, tail = sums
    live = cxx[0].diagonal() > 0
    if not silent or live.all() or not live.any():
        # Factored panel by panel, polling for Ctrl-C between them: called here, on the
        # caller's thread, it stops at once and leaves no thread computing.
        return _core.lstsq_fit_correlated(cxx, cdx, tail, ridge, threads.cores())
    taps = np.zeros((cdx.shape[1], cxx.shape[1], cxx.shape[0]))
    taps[:, live] = fit_lagged(
        (
            np.ascontiguousarray(cxx[:, live][:, :, live]),
            np.ascontiguousarray(cdx[:, :, live]),
            np.ascontiguousarray(tail[:, live]),
        ),
        ridge,
    )
    return taps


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


class UncoveredTargetWarning(UserWarning):
    """A target has energy where the identification drive had none: there the model is a
    guess, and a drive iterated on it converges slowly or not at all."""


def uncovered(
    drive: object, target: object, fs: float, *, floor_db: float = -40.0
) -> tuple[float, tuple[float, float] | None]:
    """How much of the target's energy lies where the identification drive had none.

    Both are Welch-averaged on the same lines (2 s segments, rounded up to a power of two, at
    most a quarter of the shorter record: half-hertz lines, fine enough that a road's
    1-5 Hz body modes are not smeared into a drive that starts at 5 Hz); a line is
    unexcited where the drive's power, summed over its inputs, is ``floor_db`` or more
    below its largest line.

    Parameters
    ----------
    drive : array_like, shape (samples, n_inputs)
        The identification drive.
    target : array_like, shape (samples, n_outputs)
    fs : float
        Hz.
    floor_db : float
        dB below the drive's peak line.

    Returns
    -------
    fraction : float
        Of the target's energy (summed over outputs) on unexcited lines, 0 to 1.
    band : (float, float) or None
        The lowest and highest unexcited line holding 1 % or more of that energy (Hz).
    """
    from .metrics import welch

    fs = positive_float(fs, "fs")
    u = as_signal(drive, "drive")
    d = as_signal(target, "target")
    seg = max(8, min(1 << int(np.ceil(np.log2(2 * fs))), min(u.shape[0], d.shape[0]) // 4))
    freqs, puu = welch(u - u.mean(axis=0), fs, seg)
    _, pdd = welch(d - d.mean(axis=0), fs, seg)
    excitation = puu.sum(axis=1)
    energy = pdd.sum(axis=1)
    total = energy.sum()
    if total <= 0 or excitation.max() <= 0:
        return 0.0, None
    dead = excitation < excitation.max() * 10 ** (floor_db / 10)
    fraction = float(energy[dead].sum() / total)
    heavy = np.flatnonzero(dead & (energy >= 0.01 * energy[dead].sum()))
    band = (float(freqs[heavy[0]]), float(freqs[heavy[-1]])) if fraction > 0 else None
    return fraction, band


class WeakDriveWarning(UserWarning):
    """An identification response stands too little above the rig's noise floor."""


@dataclass(frozen=True)
class NoiseFloor:
    """What a rig measures with its drive at zero: the floor an identification must clear.

    Attributes
    ----------
    fs : float
        Hz.
    rms : ndarray, shape (n_outputs,)
        Each output's noise RMS, in its unit.
    freqs : ndarray, shape (F,)
        Hz.
    psd : ndarray, shape (F, n_outputs)
        Welch PSD of the noise (unit² / Hz).
    """

    fs: float
    rms: np.ndarray
    freqs: np.ndarray
    psd: np.ndarray

    def snr_db(self, response: object) -> np.ndarray:
        """``20 log10(RMS response / RMS noise)`` per output (dB); inf on a noiseless
        output.

        Parameters
        ----------
        response : array_like, shape (samples, n_outputs)
        """
        y = as_signal(response, "response", self.rms.size)
        level = np.sqrt(np.mean((y - y.mean(axis=0)) ** 2, axis=0))
        with np.errstate(divide="ignore"):
            return 20 * np.log10(level / self.rms)

    def check(
        self, response: object, *, min_snr_db: float = 30.0, names: Sequence[str] | None = None
    ) -> np.ndarray:
        """:meth:`snr_db`, warning (:class:`WeakDriveWarning`) for each output below
        ``min_snr_db``: there the identification fits noise, and a model's inverse
        amplifies it.

        Parameters
        ----------
        response : array_like, shape (samples, n_outputs)
            The identification drive's measured response.
        min_snr_db : float
            30 dB: a model error of about 3 %.
        names : sequence of str, optional

        Returns
        -------
        ndarray, shape (n_outputs,)
        """
        snr = self.snr_db(response)
        weak = [int(i) for i in np.flatnonzero(snr < min_snr_db)]
        if weak:
            label = [names[i] if names else f"output {i}" for i in weak]
            listed = ", ".join(f"{n} ({snr[i]:.1f} dB)" for n, i in zip(label, weak, strict=True))
            warn_user(
                f"the identification drive stands less than {min_snr_db:g} dB above the "
                f"noise floor on {listed}: raise its level (within the limits) or "
                "lengthen it, or the model fits noise there",
                WeakDriveWarning,
            )
        return snr


def noise_floor(rig, seconds: float = 10.0, *, nperseg: int | None = None) -> NoiseFloor:
    """Measure ``rig`` with a zero drive for ``seconds``: its noise floor per output.

    Parameters
    ----------
    rig : Rig
    seconds : float
    nperseg : int, optional
        Welch segment (default ``fs / 10`` rounded to a power of two).

    Returns
    -------
    NoiseFloor
    """
    from .metrics import default_nperseg, welch

    fs = positive_float(rig.fs, "fs")
    k = int(round(positive_float(seconds, "seconds") * fs))
    y = as_signal(rig.run(np.zeros((k, rig.n_inputs))), "response", rig.n_outputs)
    y = y - y.mean(axis=0)  # the offset is the rig at rest, not noise
    seg = min(default_nperseg(fs) if nperseg is None else positive_int(nperseg, "nperseg"), k)
    freqs, psd = welch(y, fs, seg)
    return NoiseFloor(fs, np.sqrt(np.mean(y**2, axis=0)), freqs, psd)
