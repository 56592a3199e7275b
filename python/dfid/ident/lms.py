"""FIR identification by LMS (thesis 2.2.3): the plain and the normalized step, over passes,
with a check against least squares."""

from __future__ import annotations

import numpy as np

from .. import _core
from .._arrays import (
    check_memory,
    positive_float,
    positive_int,
    unit_interval,
    warn_user,
)
from ..exceptions import ShapeError, SingularError
from ..models import FirModel
from .lstsq import _pair, lstsq_taps

#: ``ident.lms``'s default step, as a fraction of the eq 2.28 bound (the thesis's 0.1).
LMS_SAFETY = 0.1
#: ``ident.lms``'s default μ of the normalized step: the largest at which no sample's
#: correction overshoots that sample's own error.
LMS_NORMALIZED_MU = 0.5
#: ``ident.lms(check=True)`` compares with least squares up to this many input taps ``M Q``.
CHECK_INPUT_TAPS = 4000
#: How much worse than least squares (dB of error energy) an LMS model may predict its record.
CHECK_DB = 10.0


def lms(
    drive: object,
    response: object,
    taps: int,
    *,
    fs: float,
    mu: float | None = None,
    safety: float = LMS_SAFETY,
    normalized: bool = True,
    eps: float | None = None,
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
    ``2 μ e[k] x[k] / max(eps E, ‖x[k]‖²)`` (normalized, with ``E = Q Σ_m mean(u_m²)`` the
    drive's mean window energy), shrunk by ``1 - 2 μ leakage`` (leaky).

    The default is the thesis's plain step with a guard. With ``μ`` 0.5 and ``eps`` at its
    default ``0.5 / safety``, the normalized step is ``safety / E`` (the plain step at
    ``safety`` of the eq 2.28 bound ``1 / E``) wherever a window's energy is at most
    ``eps E``, and ``μ / ‖x‖²`` above it. At ``μ`` 0.5 no sample's correction then
    overshoots that sample's own error, whatever the drive: a burst of drive energy, on
    which the plain step can diverge at any fixed fraction of its bound, shrinks the step,
    and a taper or a pause does not raise it, so the noise measured there cannot throw the
    weights. (The textbook regularizer, ``eps`` an absolute 1e-12, divides the noise of a
    taper's first samples by ``‖x‖² ≈ 0``: the weights were thrown 50-85 dB off on noisy
    cases.)

    Chosen on the worst case of random SISO cases (the four spring benches; drives about 0,
    -3.5 and -5 kN at 1.7 and 3 kN RMS, tapered from zero; no noise to 20 dB SNR) against
    the plain LMS at 0.1 with the same passes, on a held-out drive
    (``benches/python/acceptance.py --suite lms``: 40 cases, and 80 more drawn alike): no
    window of those drives reaches ``5 E``, so the default gives the plain LMS's model on
    every one. A regularizer added to the window's energy (``eps E + ‖x‖²``) departs from
    the plain step everywhere: at ``eps`` 1 and ``μ`` 0.1 (half the plain step at the mean
    level) it was 0.6-0.8 dB better in the median but up to 2.4 dB worse on the cases where
    a -5 kN offset dominates the drive's energy; at ``eps`` 4 and ``μ`` 0.5 (the plain
    step at the mean level) up to 0.9 dB worse on those, and 2.7 dB worse on the thesis's
    drive on the linear bench after 5 passes.

    Parameters
    ----------
    drive : array_like, shape (samples, n_inputs)
    response : array_like, shape (samples, n_outputs)
    taps : int
        FIR length Q.
    fs : float
        Sample rate in Hz, kept on the model.
    mu : float, optional
        The step. Default: ``LMS_NORMALIZED_MU`` (0.5) for normalized LMS (stable for
        ``0 < μ < 1`` whatever the drive), ``safety`` times the eq 2.28 bound
        ``1 / (Q Σ_m power_m)`` for plain LMS.
    safety : float
        The step as a fraction of the eq 2.28 bound, in (0, 1]: plain LMS's when ``mu`` is
        not given, the normalized step's below its guard when ``eps`` is not. A smaller step
        converges more slowly but leaves less of the measurement noise and of the rig's
        nonlinearity in the weights.
    normalized : bool
        The normalized step (the default). The thesis's plain LMS (``False``) is bounded by
        eq 2.28 in the mean only: on a band-limited drive, whose delayed samples are strongly
        correlated, it can diverge at any fixed fraction of that bound (a 1-20 Hz drive does
        at 0.25).
    eps : float
        The floor of the normalized step's divisor, relative to the drive's mean window
        energy ``E``: the step is ``μ / (eps E)`` where a window's energy is below ``eps E``
        (the drive at its usual level, a taper, a pause). Default
        ``LMS_NORMALIZED_MU / safety`` (5), which at the default ``mu`` makes that the plain
        step at ``safety``; 0 is the textbook normalized step.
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
    safety = unit_interval(safety, "safety")
    bound = _core.lms_step_bound(u, taps)  # 1 / (Q Σ_m power_m); refuses an all-zero drive
    if mu is None:
        mu = LMS_NORMALIZED_MU if normalized else safety * bound
    mu = positive_float(mu, "mu")
    eps = LMS_NORMALIZED_MU / safety if eps is None else positive_float(eps, "eps", allow_zero=True)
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
    from ..progress import ProgressBar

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
