"""System identification: FIR models by LMS (thesis 2.2.3) or least squares, H1 frequency
response estimates with coherence (2.2.2), and state-space realizations by ERA (App. C.2)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Literal, overload

import numpy as np

from . import _core
from ._arrays import as_float_array, as_signal, positive_float, positive_int, same_length
from .convolution import BlockFir, correlations
from .exceptions import ParameterError, ShapeError
from .metrics import nee
from .plants import Plant

__all__ = [
    "Frf",
    "FirModel",
    "StateSpace",
    "cascade",
    "era",
    "fxlms_inverse",
    "h1",
    "lms",
    "lstsq",
    "lstsq_inverse",
]


# From this many taps on, FIR banks are applied by FFT blocks rather than in direct form.
FFT_TAPS = 64


@dataclass
class FirModel:
    """A bank of FIR filters: output n responds to input m through ``taps[n, m, :]``.

    Parameters
    ----------
    taps : ndarray, shape (n_outputs, n_inputs, n_taps)
        Impulse responses in output units per input unit, tap q at delay q / fs.
    fs : float
        Sample rate in Hz.
    nee_history : ndarray, shape (passes, n_outputs), optional
        For LMS fits: the NEE (eq 2.51, linear ratio) of the model frozen at the end of each
        pass, run over the identification record from rest.
    prior_nee_history : ndarray, shape (passes, n_outputs), optional
        For LMS fits: the NEE of the a-priori output while the weights adapt. Lower than
        ``nee_history`` on a nonlinear plant, because moving weights track it locally.
    """

    taps: np.ndarray
    fs: float
    nee_history: np.ndarray | None = field(default=None, repr=False)
    prior_nee_history: np.ndarray | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        self.taps = as_float_array(self.taps, "taps", 3)
        self.fs = positive_float(self.fs, "fs")

    @property
    def n_outputs(self) -> int:
        return self.taps.shape[0]

    @property
    def n_inputs(self) -> int:
        return self.taps.shape[1]

    @property
    def n_taps(self) -> int:
        return self.taps.shape[2]

    @overload
    def simulate(
        self, drive: object, zi: object | None = None, *, return_state: Literal[False] = False
    ) -> np.ndarray: ...

    @overload
    def simulate(
        self, drive: object, zi: object | None = None, *, return_state: Literal[True]
    ) -> tuple[np.ndarray, np.ndarray]: ...

    def simulate(
        self, drive: object, zi: object | None = None, *, return_state: bool = False
    ) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
        """Filter ``drive`` ``(samples, n_inputs)`` through the bank, from rest or from ``zi``.

        Banks of ``FFT_TAPS`` taps or more are applied by overlap-save FFT blocks
        (:class:`dfid.convolution.BlockFir`), shorter ones in direct form in Rust; the two
        agree to rounding (~1e-13 relative).

        Parameters
        ----------
        drive : array_like, shape (samples, n_inputs)
        zi : array_like, shape (n_taps - 1, n_inputs), optional
            The input samples that preceded ``drive``, oldest first (zeros: from rest).
        return_state : bool
            Also return ``zf``, the ``zi`` for the record that follows.

        Returns
        -------
        y : ndarray, shape (samples, n_outputs)
        zf : ndarray, shape (n_taps - 1, n_inputs)
            Only with ``return_state``.
        """
        u = as_signal(drive, "drive", self.n_inputs)
        q = self.n_taps
        if zi is not None:
            zi = as_float_array(zi, "zi", 2) if q > 1 else np.zeros((0, self.n_inputs))
            if zi.shape != (q - 1, self.n_inputs):
                raise ShapeError(f"zi must have shape {(q - 1, self.n_inputs)}, got {zi.shape}")
        if q < FFT_TAPS:
            y, zf = _core.fir_apply(self.taps, u, zi)
            return (y, zf) if return_state else y
        x = u if zi is None else np.concatenate([zi, u])
        y = BlockFir(self.taps.transpose(2, 0, 1), 0, x.shape[0])(x)[x.shape[0] - u.shape[0] :]
        if not return_state:
            return y
        tail = x[-(q - 1) :]
        zf = np.concatenate([np.zeros((q - 1 - tail.shape[0], self.n_inputs)), tail])
        return y, zf

    def frf(self, freqs: object) -> np.ndarray:
        """Frequency response ``H(f) = Σ_q taps[..., q] e^{-j 2π f q / fs}`` (eq 2.30).

        Parameters
        ----------
        freqs : array_like, shape (F,)
            Frequencies in Hz.

        Returns
        -------
        ndarray, shape (F, n_outputs, n_inputs), complex
        """
        f = as_float_array(freqs, "freqs", 1)
        z = np.exp(-2j * np.pi * np.outer(f, np.arange(self.n_taps)) / self.fs)
        return np.einsum("fq,nmq->fnm", z, self.taps)

    def nee(self, drive: object, response: object) -> np.ndarray:
        """NEE (eq 2.51, linear ratio) of the model output against ``response``, per output.

        Parameters
        ----------
        drive : array_like, shape (samples, n_inputs)
        response : array_like, shape (samples, n_outputs)

        Returns
        -------
        ndarray, shape (n_outputs,)
        """
        y = as_signal(response, "response", self.n_outputs)
        return nee(y - self.simulate(drive), y)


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
    safety: float = 0.5,
    normalized: bool = False,
    eps: float = 1e-12,
    leakage: float = 0.0,
    passes: int = 1,
    score_passes: bool = True,
    initial: FirModel | None = None,
    progress: bool = False,
) -> FirModel:
    """Identify an FIR bank by LMS (thesis eq 2.25), SISO or MIMO.

    Each output is an adaptive linear combiner over the ``taps``-long windows of every
    input; the weights start at zero and move by ``2 μ e[k] x[k]`` per sample (plain), or by
    ``2 μ e[k] x[k] / (eps + ‖x[k]‖²)`` (normalized), shrunk by ``1 - 2 μ leakage`` (leaky).

    Parameters
    ----------
    drive : array_like, shape (samples, n_inputs)
    response : array_like, shape (samples, n_outputs)
    taps : int
        FIR length Q.
    fs : float
        Sample rate in Hz, kept on the model.
    mu : float, optional
        The step. Default: ``safety`` times the eq 2.28 bound ``1 / (Q Σ_m power_m)`` for
        plain LMS, ``safety`` itself for normalized LMS (stable for ``0 < μ < 1``).
    safety : float
        Fraction of the bound used when ``mu`` is not given, in (0, 1].
    normalized : bool
    eps : float
        Regularizer of the normalized step.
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

    Returns
    -------
    FirModel
        With ``nee_history`` and ``prior_nee_history``, each ``(passes, n_outputs)``.

    Raises
    ------
    DivergenceError
        If the step is too large and the weights blow up.
    """
    u, y = _pair(drive, response)
    taps = positive_int(taps, "taps")
    passes = positive_int(passes, "passes")
    fs = positive_float(fs, "fs")
    leakage = positive_float(leakage, "leakage", allow_zero=True)
    eps = positive_float(eps, "eps", allow_zero=True)
    if mu is None:
        safety = positive_float(safety, "safety")
        if safety > 1:
            raise ParameterError(f"safety must be in (0, 1], got {safety}")
        mu = safety if normalized else safety * _core.lms_step_bound(u, taps)
    mu = positive_float(mu, "mu")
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


def lstsq(drive: object, response: object, taps: int, *, fs: float, ridge: float = 0.0) -> FirModel:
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
    ridge : float
        Tikhonov term, relative to the mean input energy, for drives that do not excite
        every direction (0: none).

    Returns
    -------
    FirModel

    Raises
    ------
    SingularError
        If the drive does not determine the taps and ``ridge`` is 0.
    """
    u, y = _pair(drive, response)
    taps = positive_int(taps, "taps")
    fs = positive_float(fs, "fs")
    ridge = positive_float(ridge, "ridge", allow_zero=True)
    return FirModel(lstsq_taps(u, y, taps, ridge), fs)


def lstsq_taps(u: np.ndarray, y: np.ndarray, taps: int, ridge: float) -> np.ndarray:
    """The taps ``(N, M, Q)`` of :func:`lstsq` for checked ``(K, M)`` and ``(K, N)`` arrays."""
    if taps > u.shape[0]:
        raise ShapeError(
            f"{taps} taps cannot be fitted from {u.shape[0]} samples; "
            "record more data or use fewer taps"
        )
    m = u.shape[1]
    corr = correlations(np.concatenate([u, y], axis=1), u, taps)
    cxx = np.ascontiguousarray(corr[:, :m])
    cdx = np.ascontiguousarray(corr[:, m:])
    tail = np.ascontiguousarray(u[u.shape[0] - (taps - 1) :])
    return _core.lstsq_fit_correlated(cxx, cdx, tail, ridge)


@dataclass
class Frf:
    """A frequency response estimate.

    Attributes
    ----------
    freqs : ndarray, shape (F,)
        Hz.
    H : ndarray, shape (F, n_outputs, n_inputs), complex
    coherence : ndarray, shape (F, n_outputs)
        Multiple coherence of each output with all inputs (eq 2.7; eq 2.6 for one input).
    ordinary : ndarray, shape (F, n_outputs, n_inputs)
        Ordinary coherence of each output with each input.
    """

    freqs: np.ndarray
    H: np.ndarray
    coherence: np.ndarray
    ordinary: np.ndarray

    def coherent(self, threshold: float = 0.75) -> np.ndarray:
        """Mask ``(F,)`` of the frequencies where every output's coherence exceeds ``threshold``.

        Parameters
        ----------
        threshold : float
            Coherence level; the thesis inverts only where it exceeds 0.75.
        """
        return np.asarray((self.coherence > threshold).all(axis=1))


def _spectra(
    u: np.ndarray, y: np.ndarray, nperseg: int, noverlap: int, window: np.ndarray, detrend: bool
):
    """Averaged auto and cross spectra over Welch segments (common scale, which cancels)."""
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
    return Suu, Syu, Syy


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
    """H1 estimate ``H = S_yu S_uu⁻¹`` (eq 2.3) with ordinary and multiple coherence.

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
    import scipy.signal

    fs = positive_float(fs, "fs")
    drives: list[object] = [drive]
    responses: list[object] = [response]
    if isinstance(drive, (list, tuple)) and all(isinstance(d, np.ndarray) for d in drive):
        drives = list(drive)
        responses = list(response) if isinstance(response, (list, tuple)) else [response]
    if len(drives) != len(responses):
        raise ShapeError(f"{len(drives)} drive records but {len(responses)} response records")
    pairs = [_pair(d, r) for d, r in zip(drives, responses, strict=True)]
    m, n = pairs[0][0].shape[1], pairs[0][1].shape[1]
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
        Suu, Syu, Syy = _spectra(u, y, nperseg, noverlap, win, detrend)
        try:
            # H Suu = Syu  ⇔  Suuᵀ Hᵀ = Syuᵀ
            H = np.linalg.solve(Suu.transpose(0, 2, 1), Syu.transpose(0, 2, 1)).transpose(0, 2, 1)
        except np.linalg.LinAlgError:
            raise ShapeError(
                "the input cross-spectral matrix is singular: the drives are not independent "
                "(or are zero) at some frequency"
            ) from None
        explained = np.einsum("fnm,fnm->fn", H, Syu.conj()).real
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


@dataclass
class StateSpace:
    """A discrete-time state-space model ``x[k+1] = A x[k] + B u[k]``, ``y[k] = C x[k] + D u[k]``.

    Attributes
    ----------
    A, B, C, D : ndarray
    fs : float
        Hz.
    singular_values : ndarray, optional
        From ERA: the Hankel singular values, largest first.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    fs: float
    singular_values: np.ndarray | None = field(default=None, repr=False)

    @property
    def order(self) -> int:
        return self.A.shape[0]

    @property
    def poles(self) -> np.ndarray:
        return np.linalg.eigvals(self.A)

    def frf(self, freqs: object) -> np.ndarray:
        """``H(f) = C (zI - A)⁻¹ B + D`` at ``z = e^{j 2π f / fs}``.

        Parameters
        ----------
        freqs : array_like, shape (F,)
            Hz.

        Returns
        -------
        ndarray, shape (F, n_outputs, n_inputs), complex
        """
        f = as_float_array(freqs, "freqs", 1)
        z = np.exp(2j * np.pi * f / self.fs)
        eye = np.eye(self.order)
        return np.stack([self.C @ np.linalg.solve(zi * eye - self.A, self.B) + self.D for zi in z])

    def markov(self, length: int) -> np.ndarray:
        """Impulse response (Markov parameters) ``D, CB, CAB, ...``.

        Parameters
        ----------
        length : int
            Number of samples.

        Returns
        -------
        ndarray, shape (n_outputs, n_inputs, length)
        """
        length = positive_int(length, "length")
        out = np.empty((self.C.shape[0], self.B.shape[1], length))
        out[:, :, 0] = self.D
        x = self.B
        for k in range(1, length):
            out[:, :, k] = self.C @ x
            x = self.A @ x
        return out

    def to_plant(self) -> Plant:
        """The model as a simulated :class:`~dfid.plants.Plant`."""
        return Plant.discrete(self.A, self.B, self.C, self.D, fs=self.fs)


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
    if order is not None:
        order = positive_int(order, "order")
    tol = positive_float(tol, "tol")
    A, B, C, D, sv = _core.era_realize(y, rows, cols, order, tol)
    return StateSpace(A, B, C, D, fs, sv)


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
    from ._arrays import rng_from

    r = as_signal(reference, "reference", model.n_outputs)
    taps = positive_int(taps, "taps")
    delay = int(delay)
    if delay < 0:
        raise ParameterError(f"delay must be ≥ 0, got {delay}")
    passes = positive_int(passes, "passes")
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
    taps = positive_int(taps, "taps")
    delay = int(delay)
    if not 0 <= delay < taps + model.n_taps - 1:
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
