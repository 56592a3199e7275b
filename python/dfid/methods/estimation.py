"""Estimation-based PT-Fx-LMS (thesis chapter 5), with the Fast EB termination criterion."""

from __future__ import annotations

import numpy as np

from .._arrays import as_signal, positive_float, positive_int, unit_interval
from ..exceptions import ParameterError
from ..models import FirModel
from ..operator import ModelOperator
from ..progress import ProgressBar
from ..scaling import output_weights
from .base import checked_model, gradient_step, started

__all__ = ["EBPTFxLMS", "fast_eb_stops"]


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
        op, mu = started(self)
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
        started(self)
        self.target = as_signal(target, "target", self.model.n_outputs) * self.weights

    def relax(self, factor: float) -> None:
        """Scale the simulation step by ``factor``.

        Parameters
        ----------
        factor : float
        """
        self.mu = started(self)[1] * positive_float(factor, "factor")
