"""FIR identification by least squares on the record's lagged correlations, with the ridge
chosen from the record (``ridge="auto"``)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .. import _core, threads
from .._arrays import as_signal, check_memory, positive_float, positive_int, same_length, warn_user
from ..convolution import correlations
from ..exceptions import ParameterError, ShapeError, SingularError
from ..models import FirModel
from .checks import NoiseFitWarning, dead_band_excess, noise_fit


def _pair(drive: object, response: object) -> tuple[np.ndarray, np.ndarray]:
    u = as_signal(drive, "drive")
    y = as_signal(response, "response")
    same_length(u, y, "drive", "response")
    return u, y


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
