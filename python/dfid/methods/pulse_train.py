"""Pulse-train Fx-LMS (thesis chapter 4, MIMO chapter 6) and its estimation-based variant
(chapter 5), with the Fast EB termination criterion."""

from __future__ import annotations

import numpy as np

from .. import _core
from .._arrays import as_signal, positive_float, positive_int, unit_interval
from ..convolution import BlockFir, WindowedCirculant
from ..exceptions import ParameterError, ShapeError
from ..metrics import welch
from ..models import FirModel
from ..operator import ModelOperator, line_block, symbol
from ..plants import Plant
from ..progress import ProgressBar
from ..scaling import input_scale, output_weights
from .base import checked_model, given_step, gradient_step

__all__ = ["EBPTFxLMS", "PTFxLMS", "fast_eb_stops", "online_pass", "target_band_edge"]


def target_band_edge(target: np.ndarray, fs: float, floor_db: float = -60.0) -> float:
    """The target's upper band edge (Hz): 1.2 times the highest frequency at which some
    output's PSD is within ``floor_db`` of that output's peak.

    Parameters
    ----------
    target : ndarray, shape (samples, n_outputs)
    fs : float
    floor_db : float
    """
    from ..metrics import welch

    f, p = welch(target, fs, min(4096, target.shape[0]))
    peak = p.max(axis=0)
    level = (p / np.where(peak > 0, peak, 1.0)).max(axis=1)
    live = np.flatnonzero(level >= 10 ** (floor_db / 10))
    return float(min(1.2 * f[live[-1]], fs / 2)) if live.size else fs / 2


def _zero_phase_lowpass(edge: float, fs: float, samples: int) -> np.ndarray:
    """A zero-phase low-pass with cutoff ``edge`` whose frequency response is nowhere
    negative: a Hann-windowed sinc (transition about a fifth of ``edge`` wide) convolved
    with itself, response ``|H|²``. A negative sidelobe would turn the gradient step uphill
    there, where the model's gain (fitted to noise) can be large; this one only shrinks it.
    At most the record long."""
    length = int(min(2 * fs / (0.2 * edge), samples / 2)) | 1
    n = np.arange(length) - length // 2
    h = np.sinc(2 * edge / fs * n) * np.hanning(length + 2)[1:-1]
    h /= h.sum()
    return np.convolve(h, h)


def _started(method: PTFxLMS | EBPTFxLMS) -> tuple[ModelOperator, np.ndarray]:
    """The method's operator and step, once :meth:`start` has made them."""
    if method.op is None or method.mu is None:
        raise ParameterError("call start(target, fs) first")
    return method.op, method.mu


def fast_eb_stops(deltas: list[float], c: float) -> bool:
    """Eq 5.9: whether the slope of ``Δ`` (dB per pass) has decayed below ``c`` times its
    initial slope.

    The thesis states it as ``m_s < c m_i`` for a Δ that grows from the measured response,
    ``m_i > 0``. When Δ shrinks at first (``m_i < 0``) that form inverts: it never holds
    while the slope decays toward zero, and holds at once when it steepens. The decay of
    the slope's magnitude, ``|m_s| < c |m_i|``, is what the criterion means either way.

    Parameters
    ----------
    deltas : list of float
        ``Δ_1 .. Δ_s`` of the sequence so far (at least three).
    c : float
        The ratio, in (0, 1).
    """
    if len(deltas) < 3 or min(deltas[0], deltas[1], deltas[-2], deltas[-1]) <= 0:
        return False
    m_i = 10 * np.log10(deltas[1] / deltas[0])
    m_s = 10 * np.log10(deltas[-1] / deltas[-2])
    return bool(abs(m_s) < c * abs(m_i))


#: The per-line step's floor under ``σmax(Ĝ(f))²``, relative to λmax: lines the model
#: transmits 20 dB below its strongest take at most 10² times the strongest line's step.
LINE_FLOOR = 1e-2
#: Lines whose target power is below this share of the target's strongest line keep the
#: whole-band step: where the target asks for nothing a larger step only amplifies the
#: model's errors (and a target's onset, which is broadband).
LINE_TARGET_SHARE = 1e-4


def _target_lines(target: np.ndarray, weights: np.ndarray, size: int, fs: float) -> np.ndarray:
    """The power of the target, output ``i`` weighted by ``weights[i]``, on the
    ``size // 2 + 1`` lines, summed over outputs, relative to its largest line."""
    if target.shape[0] >= size:
        power = welch(target, fs, size)[1] @ weights**2
    else:
        power = (np.abs(np.fft.rfft(target, n=size, axis=0)) ** 2) @ weights**2
    top = power.max()
    return power / top if top > 0 else np.ones_like(power)


class PTFxLMS:
    """Pulse-train Fx-LMS (eq 4.10; MIMO with a step per path, 6.2).

    Each rig run is one pass of the update over the played record. Within a pass no drive
    sample is read after it is written, so the pass equals ``u += μ Ĝᵀ e``: computed by FFT
    (``fast=True``, O(K log K)) or by the literal per-sample loop in Rust; they agree to
    ~1e-12.

    Parameters
    ----------
    model : FirModel
        The identified plant, taps ``(N, M, Q)``.
    mu : float or array_like, shape (N, M), optional
        Step. Default from ``step``.
    safety : float
        The fraction of the stability limit the default step takes, in (0, 1]: of
        ``2 / λmax(ĜᵀĜ)`` with ``step="svd"``, of ``2 / σmax(Ĝ(f))²`` on each line with
        ``step="line"``, of twice the Gauss-Newton step on each line with ``step="gram"``.
    step : {"auto", "svd", "line", "gram", "eq6.1"}
        The default step rule. ``"svd"``: one step from the model's largest singular value,
        ``safety · 2 / λmax(ĜᵀĜ)`` (see :func:`dfid.methods.base.gradient_step`), the
        thesis's kind of step. ``"line"``: a step per frequency line,
        ``safety · 2 / (σmax(Ĝ(f))² + 10⁻² λmax)`` where the target has energy (the
        whole-band step elsewhere), applied to each gradient as a windowed
        block circulant (:class:`dfid.convolution.WindowedCirculant`, symmetric positive
        definite, so still a descent direction): the lines where the model is weak are no
        longer starved by the one where it is strongest. ``"gram"``: a matrix per line,
        ``safety · 2 (Ĝ(f)ᴴĜ(f) + 10⁻² λmax I)⁻¹``, so that within a line the directions the
        model transmits weakly are no longer starved by the strongest either: each pass is
        then a damped Gauss-Newton step line by line, a departure from the thesis's
        gradient (still a descent direction). ``"auto"`` (the default) is ``"gram"`` on a
        MIMO model and ``"svd"`` on a SISO one (and with ``fast=False``, whose literal loop
        takes one step per path). The thesis's eq 6.1 (``"eq6.1"``) is available but
        fragile.
    fos : float
        Factor of safety of eq 6.1.
    wrap : bool
        Treat the record as one period (the thesis's ``q = k mod K``): errors in the first
        Q - 1 samples also update the end of the drive. Off by default: a target that
        starts and ends at rest gains nothing from it.
    fast : bool
        FFT form of the pass instead of the literal loop.
    output_weights : {"target", None} or array_like, shape (N,)
        Per-output weights of the cost (see :func:`dfid.scaling.output_weights`); they
        matter only for MIMO rigs whose outputs differ in unit or scale.
    scale_inputs : bool
        Take the gradient step in scaled drive coordinates (see
        :func:`dfid.scaling.input_scale`): a consistent per-input step, unlike eq 6.1's
        per-path one. No effect on a single-input rig; off for the literal thesis algorithm.
    band : "target", "whole", float or None
        Confine the step to the target's band: the step size is set by the model's gain
        below the band edge only, and each update is low-passed there (zero phase), so the
        drive gains nothing above it. ``"target"`` (the default) takes the edge from the
        target within the adapted samples (:func:`target_band_edge`), a number gives it in
        Hz, ``"whole"`` or ``None`` is the thesis's whole-band step, which the literal loop
        (``fast=False``) always takes. A model identified on a noisy rig fits the noise
        where the identification drive had no energy; its gain there set the whole-band step
        (15x too small at 40 dB SNR on the mild cubic, 100x at 30 dB) and its update put
        noise into the drive.
    """

    name = "PT-Fx-LMS"

    def __init__(
        self,
        model: FirModel,
        mu: float | np.ndarray | None = None,
        *,
        safety: float = 0.5,
        step: str = "auto",
        fos: float = 50.0,
        wrap: bool = False,
        fast: bool = True,
        output_weights: str | np.ndarray | None = "target",
        scale_inputs: bool = True,
        band: str | float | None = "target",
    ) -> None:
        self.model = checked_model(model)
        self._mu_given = None if mu is None else given_step(mu)
        if band == "whole":
            band = None
        elif band is not None and band != "target":
            if isinstance(band, str):
                raise ParameterError(f"band must be 'target', 'whole' or a frequency, got {band!r}")
            band = positive_float(band, "band")
        self.band = band
        self.edge: float | None = None
        self.scale_inputs = bool(scale_inputs)
        self.safety = unit_interval(safety, "safety")
        if step not in ("auto", "svd", "line", "gram", "eq6.1"):
            raise ParameterError(
                f"step must be 'auto', 'svd', 'line', 'gram' or 'eq6.1', got {step!r}"
            )
        mimo = self.model.n_inputs > 1 or self.model.n_outputs > 1
        if step == "auto":
            step = "gram" if mimo and fast else "svd"
        if step in ("line", "gram") and not fast:
            raise ParameterError(f"the per-line step {step!r} needs the FFT pass (fast=True)")
        self.rule = step
        self.fos = positive_float(fos, "fos")
        self.wrap = bool(wrap)
        self.fast = bool(fast)
        self.output_weights = output_weights
        self.mu: np.ndarray | None = None
        self.op: ModelOperator | None = None
        self.per_line: WindowedCirculant | None = None
        self.history: list[dict] = []

    def start(self, target: np.ndarray, fs: float, mask: np.ndarray | None = None) -> None:
        """Prepare the model operator and the step for ``target``.

        Parameters
        ----------
        target : ndarray, shape (samples, n_outputs)
        fs : float
        mask : ndarray of bool, shape (samples,), optional
            The adapted samples; the replication loop confines the update to them.
        """
        d = as_signal(target, "target", self.model.n_outputs)
        self.weights = output_weights(d, self.output_weights)
        taps = self.model.taps * self.weights[:, None, None]
        self.scale = input_scale(taps) if self.scale_inputs else np.ones(self.model.n_inputs)
        self.weighted = FirModel(taps * self.scale[None, :, None], self.model.fs)
        self.op = ModelOperator(self.weighted, d.shape[0], wrap=self.wrap)
        self.per_line = None
        mask = None if mask is None or np.all(mask) else np.asarray(mask, bool)
        adapted = d if mask is None else d[mask]  # the samples adapted
        if self.rule in ("line", "gram") and self._mu_given is None:
            self.mu = np.ones((self.model.n_outputs, self.model.n_inputs))
            self.per_line = self._line_steps(self.op, adapted, fs)
        else:
            rule = "svd" if self.rule in ("line", "gram") else self.rule
            self.mu = gradient_step(self.op, self._mu_given, self.safety, rule, self.fos)
        self.edge = None
        if self.band is not None and self.fast:
            edge = target_band_edge(adapted, fs) if self.band == "target" else float(self.band)
            if edge < 0.45 * fs:
                self.edge = edge
                h = _zero_phase_lowpass(edge, fs, d.shape[0])
                self._lowpass = BlockFir(h[:, None, None], h.size // 2, d.shape[0])
                if self._mu_given is None and self.rule == "svd":
                    self.mu = self.mu * (self.op.lambda_max() / self.op.lambda_max(edge))
        self.history = []

    def _line_steps(self, op: ModelOperator, target: np.ndarray, fs: float) -> WindowedCirculant:
        """``safety · 2 / (σmax(Ĝ(f))² + floor)`` on the lines that carry the target's
        energy, the whole-band step ``safety · 2 / λmax`` on the others, as an operator on
        drives."""
        size = line_block(self.model.n_taps, op.samples)
        g = symbol(op.model.taps, size)
        gram = np.einsum("fnm,fnk->fmk", g.conj(), g)
        lam = op.lambda_max()
        carried = _target_lines(target, self.weights, size, fs) >= LINE_TARGET_SHARE
        if self.rule == "gram":
            eye = np.eye(gram.shape[1])
            steps = np.broadcast_to(self.safety * 2.0 / lam * eye, gram.shape).astype(complex)
            steps[carried] = (
                self.safety * 2.0 * np.linalg.inv(gram[carried] + LINE_FLOOR * lam * eye)
            )
            return WindowedCirculant(steps, size)
        largest = np.linalg.eigvalsh(gram)[:, -1]
        step = np.full(largest.shape, self.safety * 2.0 / lam)
        step[carried] = self.safety * 2.0 / (largest[carried] + LINE_FLOOR * lam)
        return WindowedCirculant(step[:, None, None], size)

    def pass_(self, drive: np.ndarray, error: np.ndarray) -> np.ndarray:
        """One pass: the drive updated by the error it produced.

        Parameters
        ----------
        drive : ndarray, shape (samples, n_inputs)
        error : ndarray, shape (samples, n_outputs)
        """
        op, mu = _started(self)
        error = error * self.weights
        v = drive / self.scale
        if self.fast:
            step = op.adjoint(error, weights=mu)
            if self.per_line is not None:
                step = self.per_line(step)
            if self.edge is not None:
                step = self._lowpass(step)
            v = v + step
        else:
            v = _core.pt_batch_pass(self.weighted.taps, mu, v, error, self.wrap)
        return v * self.scale

    def update(self, drive: np.ndarray, response: np.ndarray, error: np.ndarray) -> np.ndarray:
        """The drive after one pass over the played record.

        Parameters
        ----------
        drive : ndarray, shape (samples, n_inputs)
        response : ndarray, shape (samples, n_outputs)
        error : ndarray, shape (samples, n_outputs)
        """
        # With the per-line step, mu is its gain (1 until relaxed): the steps are per line.
        self.history.append({"mu": float(_started(self)[1].max()), "step": self.rule})
        return self.pass_(drive, error)

    def relax(self, factor: float) -> None:
        """Scale the step by ``factor``.

        Parameters
        ----------
        factor : float
        """
        self.mu = _started(self)[1] * positive_float(factor, "factor")


def online_pass(
    plant: Plant,
    model: FirModel,
    drive: object,
    target: object,
    mu: float | np.ndarray,
    *,
    wrap: bool = False,
) -> tuple[np.ndarray, np.ndarray]:
    """One online PT-Fx-LMS pass, the thesis's simulation set-up: ``plant`` is stepped in
    Rust from rest sample by sample, and the drive is updated from each sample's error as it
    goes. Without ``wrap`` this equals playing the drive and then applying the batch pass.

    Parameters
    ----------
    plant : Plant
    model : FirModel
    drive : array_like, shape (samples, n_inputs)
    target : array_like, shape (samples, n_outputs)
    mu : float or array_like, shape (n_outputs, n_inputs)
    wrap : bool

    Returns
    -------
    drive : ndarray, shape (samples, n_inputs)
        Updated.
    response : ndarray, shape (samples, n_outputs)
        What the plant did during the pass.
    """
    u = as_signal(drive, "drive", model.n_inputs)
    d = as_signal(target, "target", model.n_outputs)
    if u.shape[0] != d.shape[0]:
        raise ShapeError(f"drive has {u.shape[0]} samples but target has {d.shape[0]}")
    steps = np.ascontiguousarray(
        np.broadcast_to(np.asarray(mu, float), (model.n_outputs, model.n_inputs))
    )
    plant.reset()
    return _core.pt_online_pass(plant._handle, model.taps, steps, u, d, bool(wrap))


class EBPTFxLMS:
    """Estimation-based PT-Fx-LMS (chapter 5): between rig runs, ``sims`` passes against the
    FIR model, toward the target augmented by the model's last miss.

    Before run p's simulations, ``δ_p = ε_{p-1} - γ_{p-1} = Ĝ u_{p-1} - y_{p-1}`` (eq 5.1) and
    the simulations chase ``D_p = d + δ_p`` (eq 5.2): ``u ← u + μ_s Ĝᵀ (D_p - Ĝ u)`` (5.5). With
    ``stop_ratio = c`` (Fast EB, eqs 5.7-5.9) a sequence stops at the first s > 2 where the slope
    ``m_s = 10 log10(Δ_s / Δ_{s-1})`` of ``Δ_s = ‖z_s - y_{p-1}‖²`` has decayed below ``c`` times
    the initial slope ``m_i = 10 log10(Δ_2 / Δ_1)`` (:func:`fast_eb_stops`); never in the first
    sequence.

    Parameters
    ----------
    model : FirModel
    mu_s : float or array_like, shape (N, M), optional
        Simulation step; default ``safety · 2 / λmax(ĜᵀĜ)``.
    sims : int
        Simulation passes per rig run, S.
    stop_ratio : float, optional
        c in (0, 1): enables the Fast EB termination.
    safety : float
        The fraction of the stability limit ``2 / λmax(ĜᵀĜ)`` the default step takes, in
        (0, 1].
    wrap : bool
        Treat the record as one period (see :class:`PTFxLMS`).
    output_weights : {"target", None} or array_like, shape (N,)
        Per-output weights of the cost (MIMO).
    progress : bool
        A progress bar over each sequence's simulation passes (on a terminal).
    """

    name = "EB-PT-Fx-LMS"

    def __init__(
        self,
        model: FirModel,
        mu_s: float | np.ndarray | None = None,
        *,
        sims: int = 20,
        stop_ratio: float | None = None,
        safety: float = 0.5,
        wrap: bool = False,
        output_weights: str | np.ndarray | None = "target",
        progress: bool = False,
    ) -> None:
        self.model = checked_model(model)
        self.output_weights = output_weights
        self.progress = bool(progress)
        self._mu_given = mu_s
        self.sims = positive_int(sims, "sims")
        if stop_ratio is not None and not 0 < float(stop_ratio) < 1:
            raise ParameterError(f"stop_ratio must be in (0, 1), got {stop_ratio}")
        self.stop_ratio = None if stop_ratio is None else float(stop_ratio)
        self.safety = unit_interval(safety, "safety")
        self.wrap = bool(wrap)
        self.mu: np.ndarray | None = None
        self.op: ModelOperator | None = None
        self.target: np.ndarray | None = None
        self.history: list[dict] = []

    def start(self, target: np.ndarray, fs: float, mask: np.ndarray | None = None) -> None:
        """Prepare for ``target``.

        Parameters
        ----------
        target : ndarray, shape (samples, n_outputs)
        fs : float
        mask : ndarray of bool, shape (samples,), optional
            The adapted samples: the simulations change the drive and chase the target only
            there.
        """
        d = as_signal(target, "target", self.model.n_outputs)
        # The whole sequence runs in weighted output space: W d, W y, W Ĝ.
        self.weights = output_weights(d, self.output_weights)
        self.target = d * self.weights
        k = self.target.shape[0]
        self.mask = np.ones(k, bool) if mask is None else np.asarray(mask, bool)
        weighted = FirModel(self.model.taps * self.weights[:, None, None], self.model.fs)
        self.op = ModelOperator(weighted, self.target.shape[0], wrap=self.wrap)
        self.mu = gradient_step(self.op, self._mu_given, self.safety, "svd", 1.0)
        self.history = []

    def update(self, drive: np.ndarray, response: np.ndarray, error: np.ndarray) -> np.ndarray:
        """Run one simulation sequence from the played drive.

        Parameters
        ----------
        drive : ndarray, shape (samples, n_inputs)
        response : ndarray, shape (samples, n_outputs)
        error : ndarray, shape (samples, n_outputs)
            Target minus response, zero outside the adapted slices.
        """
        op, mu = _started(self)
        keep = self.mask[:, None]
        response = response * self.weights
        z = op.apply(drive)
        delta = z - response  # ε_{p-1} - γ_{p-1}
        first = not self.history
        goal = np.where(keep, self.target + delta, z)  # D_p; outside the slices, no pull
        u = drive
        deltas: list[float] = []
        sim_nee: list[float] = []
        energy = float(np.sum(goal**2)) or 1.0
        stop_at = None
        bar = ProgressBar(self.sims, "simulation pass", enabled=None if self.progress else False)
        for s in range(1, self.sims + 1):
            u = np.where(keep, u + op.adjoint(goal - z, weights=mu), drive)
            z = op.apply(u)
            sim_nee.append(float(np.sum((goal - z) ** 2)) / energy)
            deltas.append(float(np.sum((z - response) ** 2)))
            bar.update(s, f"NEE_s {10 * np.log10(max(sim_nee[-1], 1e-300)):7.2f} dB")
            if self.stop_ratio and not first and s > 2 and fast_eb_stops(deltas, self.stop_ratio):
                stop_at = s
                break
        bar.close()
        self.history.append(
            {
                "sims": len(deltas),
                "stopped_early": stop_at is not None,
                "nee_sim_db": 10 * np.log10(max(sim_nee[-1], 1e-300)),
                "delta_db": [10 * np.log10(max(v, 1e-300)) for v in deltas],
            }
        )
        return u

    def retarget(self, target: np.ndarray) -> None:
        """A level ramp stepped the target up: the weights and the step stay.

        Parameters
        ----------
        target : ndarray, shape (samples, n_outputs)
        """
        _started(self)
        self.target = as_signal(target, "target", self.model.n_outputs) * self.weights

    def relax(self, factor: float) -> None:
        """Scale the simulation step by ``factor``.

        Parameters
        ----------
        factor : float
        """
        self.mu = _started(self)[1] * positive_float(factor, "factor")
