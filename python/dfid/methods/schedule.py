"""NewtonILC's scheduled correction: how the rig's tangent moves with the response level
along a run, which a time-invariant model cannot follow."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..ident.lstsq import lstsq_taps
from ..models import FirModel

__all__ = ["ScheduledCorrection", "Stretch"]

#: At most this many samples of a run-to-run difference enter a fit (the stretch where the
#: response moved most): enough for a few thousand taps, and a fit's memory stays bounded.
FIT_SAMPLES = 1 << 18
#: The correction is applied this many samples at a time (its basis is never record-sized).
BLOCK = 1 << 16


class Stretch(NamedTuple):
    """The part of a run-to-run step a fit uses (see :meth:`ScheduledCorrection.stretch`)."""

    #: The two runs' mean response over the stretch, ``(stretch, n_outputs)``.
    level: np.ndarray
    #: Their response change ``Δy`` over it, ``(stretch, n_outputs)``.
    change: np.ndarray
    #: Their drive change from ``lead`` samples before it, ``(lead + stretch, n_inputs)``.
    drive_change: np.ndarray
    lead: int


class ScheduledCorrection:
    """The part of a run-to-run response change that the (refitted) model misses, as a
    function of where the response is.

    For a step from run a to run b, the miss ``m = Δy - Ĝ Δu`` is modelled as

        ``m(t) ≈ Σ_j (H_j * (He_j(z(t)) Δy))(t)``,  ``j = 0 … order``,

    with ``z`` the two runs' mean response, normalised per output by the target's mean and
    standard deviation, ``He_j`` the probabilists' Hermite polynomials (``He_0 = 1``), and
    ``H_j`` causal FIR filters from every output to every output, fitted by ridge least
    squares. On a Lur'e plant whose nonlinearity is a function of a measured response
    (``m ÿ + b ẏ + k y + φ(y) = F``), the tangent's deviation from a linear model is a
    multiplication by ``φ'(y(t))`` inside a filter: ``order = 2`` is exact for a cubic
    spring's, and a few terms follow a piecewise one.

    The Newton step asks for the response change ``Δy = e``. The miss that change brings is
    predicted at the schedule of the midpoint between the last response and the target,
    ``y + e/2``, and :meth:`subtract` takes it off the error the model must make up:
    ``Ĝ Δu = e - m̂(e)``.

    Where the miss does not follow the measured level (the 7-post car's tyres lift off and
    its dampers switch with velocities it does not measure), a fit still explains some of
    the step it was fitted to and little of the next. So each fit is cross-checked: a fit to
    either half of the stretch predicts the other, and the filters are shrunk by the share
    of those predictions that the miss bears out (:attr:`gain`, in [0, 1]).

    Parameters
    ----------
    mean, std : ndarray, shape (n_outputs,)
        The normalisation of the schedule ``z`` (the target's, in the space of ``y``).
    order : int
        Highest Hermite order, ≥ 1.
    taps : int
        Length of every ``H_j`` (samples).
    ridge : float
        Ridge of the fit, relative to the regressors' energy.
    fs : float
        Sample rate (Hz).
    """

    def __init__(
        self, mean: np.ndarray, std: np.ndarray, order: int, taps: int, ridge: float, fs: float
    ) -> None:
        self.mean = np.asarray(mean, float)
        self.std = np.where(np.asarray(std, float) > 0, std, 1.0)
        self.order = int(order)
        self.taps = int(taps)
        self.ridge = float(ridge)
        self.fs = float(fs)
        self.filters: FirModel | None = None
        self.gain = 0.0

    def _basis(self, level: np.ndarray, change: np.ndarray) -> np.ndarray:
        """``[He_0(z) Δy, He_1(z) Δy, …]``, shape ``(samples, (order + 1) n_outputs)``."""
        z = (level - self.mean) / self.std
        out = np.empty((z.shape[0], (self.order + 1) * z.shape[1]))
        n = z.shape[1]
        previous, current = np.ones_like(z), z
        out[:, :n] = change
        for j in range(1, self.order + 1):
            np.multiply(current, change, out=out[:, j * n : (j + 1) * n])
            previous, current = current, z * current - j * previous
        return out

    def fit(self, steps: list[tuple[np.ndarray, np.ndarray, np.ndarray]]) -> float:
        """Fit the filters to run-to-run steps.

        Parameters
        ----------
        steps : list of (level, change, miss)
            Per step (see :meth:`step`), the two runs' mean response, the response change
            ``Δy`` and the miss ``Δy - Ĝ Δu``, each ``(samples, n_outputs)``.

        Returns
        -------
        float
            The miss a fit to one half of the steps leaves of the other's, after the
            shrinkage, in dB of the miss (0: the correction explains nothing it was not
            fitted to).
        """
        x = np.concatenate([self._basis(level, change) for level, change, _ in steps])
        m = np.concatenate([miss for _, _, miss in steps])
        half = x.shape[0] // 2
        taps = max(1, min(self.taps, half // 2))
        # Each half's fit predicts the other half: the least-squares multiple of those
        # predictions that matches the miss is the share of a fit that carries over to a
        # step it was not fitted to (0.8-1 on the thesis's cubic springs, 0.5-0.8 on the
        # piecewise one, 0.1-0.8 on the 7-post car, whose tyres and dampers do not follow a
        # measured level). The correction is the fit to the whole stretch, shrunk by that
        # share.
        along = power = 0.0
        for fitted, tested, before in (
            (slice(0, half), slice(half, None), x[half - taps + 1 : half]),
            (slice(half, None), slice(0, half), None),
        ):
            if not np.any(x[fitted]):  # a step that moved one half only: it predicts nothing
                continue
            taps_half = lstsq_taps(x[fitted], m[fitted], taps, self.ridge, silent=True)
            predicted = FirModel(taps_half, self.fs).simulate(x[tested], before)
            along += float(np.vdot(m[tested], predicted))
            power += float(np.vdot(predicted, predicted))
        total = float(np.vdot(m, m))
        self.gain = float(np.clip(along / power, 0.0, 1.0)) if power > 0 else 0.0
        self.filters = (
            FirModel(self.gain * lstsq_taps(x, m, taps, self.ridge, silent=True), self.fs)
            if self.gain > 0
            else None
        )
        if total == 0:
            return 0.0
        left = total - 2 * self.gain * along + self.gain**2 * power
        return 10 * float(np.log10(max(left / total, 1e-30)))

    def stretch(
        self, before: tuple[np.ndarray, np.ndarray], after: tuple[np.ndarray, np.ndarray], lead: int
    ) -> Stretch:
        """What a step between two runs leaves for :meth:`step`: the ``FIT_SAMPLES`` where the
        response moved most, with the drive change from ``lead`` samples before them.

        Parameters
        ----------
        before, after : (ndarray, ndarray)
            The runs' drive ``(samples, n_inputs)`` and response ``(samples, n_outputs)``.
        lead : int
            Samples of drive change kept before the stretch: a model with ``lead + 1``
            taps then simulates the stretch exactly.
        """
        change = after[1] - before[1]
        rows = _loudest(change, FIT_SAMPLES)
        first = max(0, rows.start - lead)
        return Stretch(
            0.5 * (before[1][rows] + after[1][rows]),
            np.ascontiguousarray(change[rows]),
            after[0][first : rows.stop] - before[0][first : rows.stop],
            rows.start - first,
        )

    def step(self, stretch: Stretch, model: FirModel) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """What :meth:`fit` takes of a step: its level, response change and the miss
        ``Δy - Ĝ Δu`` of ``model`` over the stretch (see :meth:`stretch`).

        Parameters
        ----------
        stretch : Stretch
        model : FirModel
            The model whose miss is fitted, at most ``stretch.lead + 1`` taps long.

        Returns
        -------
        level, change, miss : ndarray, shape (stretch, n_outputs)
        """
        miss = stretch.change - model.simulate(stretch.drive_change)[stretch.lead :]
        return stretch.level, stretch.change, miss

    def subtract(self, response: np.ndarray, error: np.ndarray) -> None:
        """``e ← e - m̂(e)``, in place: the error the model must make up for the response to
        change by ``error`` (unchanged before the first :meth:`fit`).

        Parameters
        ----------
        response, error : ndarray, shape (samples, n_outputs)
        """
        if self.filters is None:
            return
        history = None
        for start in range(0, error.shape[0], BLOCK):
            rows = slice(start, start + BLOCK)
            basis = self._basis(response[rows] + 0.5 * error[rows], error[rows])
            miss, history = self.filters.simulate(basis, history, return_state=True)
            error[rows] -= miss


def _loudest(change: np.ndarray, length: int) -> slice:
    """The ``length`` consecutive samples where ``change`` carries most energy."""
    k = change.shape[0]
    if k <= length:
        return slice(0, k)
    energy = np.concatenate([[0.0], np.cumsum(np.einsum("kn,kn->k", change, change))])
    start = int(np.argmax(energy[length:] - energy[:-length]))
    return slice(start, start + length)
