"""Pulse-train Fx-LMS (thesis chapter 4, MIMO chapter 6)."""

from __future__ import annotations

import numpy as np

from .. import _core
from .._arrays import as_signal, positive_float, unit_interval
from ..convolution import BlockFir
from ..exceptions import ParameterError, ShapeError
from ..metrics import welch
from ..models import FirModel
from ..operator import ModelOperator
from ..plants import Plant
from ..scaling import input_scale, output_weights
from .base import checked_model, given_step, gradient_step, started
from .line_steps import LINE_FLOOR, LineSteps

__all__ = ["PTFxLMS", "online_pass", "target_band_edge"]


def target_band_edge(target: np.ndarray, fs: float, floor_db: float = -60.0) -> float:
    """The target's upper band edge (Hz): 1.2 times the highest frequency at which some
    output's PSD is within ``floor_db`` of that output's peak.

    Parameters
    ----------
    target : ndarray, shape (samples, n_outputs)
    fs : float
    floor_db : float
    """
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
        ``safety · 2 / (σmax(Ĝ(f))² + floor · λmax)`` where the target has energy (the
        whole-band step elsewhere): the lines where the model is weak are no longer starved
        by the one where it is strongest. ``"gram"``: a matrix per line,
        ``safety · 2 (Ĝ(f)ᴴĜ(f) + floor · λmax I)⁻¹``, so that within a line the directions
        the model transmits weakly are no longer starved by the strongest either: each pass
        is then a damped Gauss-Newton step line by line, a departure from the thesis's
        gradient. Both act as a windowed block circulant
        (:class:`dfid.convolution.WindowedCirculant`) on the gradient, taken over the record
        extended by half a block before its start
        (:class:`dfid.methods.line_steps.LineSteps`). The floor is ``line_floor``'s.
        ``"auto"`` (the default) is ``"gram"`` on a MIMO model and ``"svd"`` on a SISO one
        (and with ``fast=False``, whose literal loop takes one step per path). The thesis's
        eq 6.1 (``"eq6.1"``) is available but fragile.
    line_floor : "adaptive" or float
        The floor of the per-line steps, relative to λmax. ``"adaptive"`` (the default)
        starts at 10⁻² and moves it by a trust region
        (:class:`dfid.methods.line_steps.LineSteps`): down tenfold after a run whose error
        fell by more than 3/4 of what the model predicted for the drive played, up tenfold
        after one that fell by less than 1/4 or was rejected (and never back down to the
        floor of a rejected step), within 10⁻⁸..1. A number fixes it there. A direction a
        line does not transmit at all (a rig of more inputs than outputs) takes the
        whole-band step whatever the floor.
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
        line_floor: str | float = "adaptive",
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
        if line_floor != "adaptive":
            if isinstance(line_floor, str):
                raise ParameterError(
                    f"line_floor must be 'adaptive' or a number, got {line_floor!r}"
                )
            line_floor = positive_float(line_floor, "line_floor")
        self.line_floor = line_floor
        self.fos = positive_float(fos, "fos")
        self.wrap = bool(wrap)
        self.fast = bool(fast)
        self.output_weights = output_weights
        self.mu: np.ndarray | None = None
        self.op: ModelOperator | None = None
        self.per_line: LineSteps | None = None
        self._played: tuple[np.ndarray, np.ndarray] | None = None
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
            adaptive = self.line_floor == "adaptive"
            self.per_line = LineSteps(
                self.op,
                adapted,
                self.weights,
                fs,
                self.rule,
                self.safety,
                LINE_FLOOR if isinstance(self.line_floor, str) else float(self.line_floor),
                adaptive,
            )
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
        self.mask = mask
        self._played = None
        self.history = []

    def pass_(self, drive: np.ndarray, error: np.ndarray) -> np.ndarray:
        """One pass: the drive updated by the error it produced.

        Parameters
        ----------
        drive : ndarray, shape (samples, n_inputs)
        error : ndarray, shape (samples, n_outputs)
        """
        op, mu = started(self)
        error = error * self.weights
        v = drive / self.scale
        if self.fast:
            if self.per_line is not None:
                step = self.per_line(error) * float(mu.max())
            else:
                step = op.adjoint(error, weights=mu)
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
        op, mu = started(self)
        if self.per_line is not None:
            self._judge(op, drive, error)
        # With the per-line step, mu is its gain (1 until relaxed): the steps are per line.
        entry: dict = {"mu": float(mu.max()), "step": self.rule}
        if self.per_line is not None:
            entry["floor"] = self.per_line.floor
            # The replication loop hands read-only arrays it never changes: kept as they are.
            self._played = (_kept(drive), _kept(error))
        self.history.append(entry)
        return self.pass_(drive, error)

    def _judge(self, op: ModelOperator, drive: np.ndarray, error: np.ndarray) -> None:
        """Tell the per-line steps how the run just played bore out the model: the fall of
        the (weighted) error it achieved from the run before, and the fall the model
        predicted for the drive it played."""
        if self._played is None or self.per_line is None:
            return
        before, e_before = self._played
        change = op.apply((drive - before) / self.scale)  # weighted, like the error's fall
        if self.mask is not None:
            change[~self.mask] = 0.0
        w = self.weights
        # ‖W e‖² and ‖W e‖² - ‖W e - c‖² = 2 (W e)ᵀc - ‖c‖², channel by channel: no copy.
        start = float(np.einsum("kn,kn->n", e_before, e_before) @ w**2)
        predicted = 2 * float(np.einsum("kn,kn->n", e_before, change) @ w) - float(
            np.einsum("kn,kn->", change, change)
        )
        if predicted > 1e-12 * start:
            now = float(np.einsum("kn,kn->n", error, error) @ w**2)
            self.per_line.judge(start - now, predicted)

    def rejected(self, proposal: np.ndarray, response: np.ndarray) -> None:
        """The run of ``proposal`` made the error grow: the per-line floor rises (the
        replication loop halves the step as well).

        Parameters
        ----------
        proposal : ndarray, shape (samples, n_inputs)
        response : ndarray, shape (samples, n_outputs)
        """
        if self.per_line is not None:
            self.per_line.rejected()

    def retarget(self, target: np.ndarray) -> None:
        """A level ramp stepped the target up: the next run's error is not comparable with
        the last one's, so the trust region skips it.

        Parameters
        ----------
        target : ndarray, shape (samples, n_outputs)
        """
        self._played = None

    def relax(self, factor: float) -> None:
        """Scale the step by ``factor``.

        Parameters
        ----------
        factor : float
        """
        self.mu = started(self)[1] * positive_float(factor, "factor")


def _kept(x: np.ndarray) -> np.ndarray:
    """``x`` itself if nobody can write to it, else a copy."""
    return x if isinstance(x, np.ndarray) and not x.flags.writeable else np.array(x)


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
