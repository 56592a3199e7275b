"""What a replication produces and warns of: :class:`ReplicationResult`, the warnings of
the loop, and the mask of the time slices it adapts in."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from .exceptions import ParameterError
from .reach import Reach

__all__ = [
    "ClipWarning",
    "ConvergenceWarning",
    "LagWarning",
    "ReplicationResult",
    "ResponseWarning",
    "slice_mask",
]


class ConvergenceWarning(UserWarning):
    """The run budget ended before the target NEE was reached."""


class ClipWarning(UserWarning):
    """A method's proposal broke the drive limits and was clipped to them before it was
    played."""


class ResponseWarning(UserWarning):
    """A measured response went over a warning level of the :class:`dfid.ResponseLimits`."""


class LagWarning(UserWarning):
    """The rig's measurement lags (or leads) the model's prediction of it: the updates then
    chase a shifted error and stall."""


@dataclass
class ReplicationResult:
    """What a replication produced (scipy ``OptimizeResult`` vocabulary).

    Attributes
    ----------
    drive, response, error : ndarray
        The best accepted run's drive ``(samples, n_inputs)``, response and error
        ``(samples, n_outputs)`` (error = target - response).
    nee_db : ndarray, shape (runs, n_outputs)
        NEE of every rig run, in dB, over the whole record; run 0 plays the initial drive.
    max_abs_error : ndarray, shape (runs, n_outputs)
    accepted : ndarray of bool, shape (runs,)
        False for runs discarded by a step relaxation.
    runs : int
        Rig runs made.
    status : int
        0: reached ``tol_db`` or met ``stop``; 1: used the run budget; 2: stopped after
        ``max_relaxations`` consecutive rejected runs; 3: stopped by the callback; 4: a
        response went over an abort level (the run is rejected).
    success : bool
        ``status == 0``.
    message : str
    relaxations : list of dict
        One per rejected run: ``run``, ``factor``, ``nee_db`` of the rejected run.
    clipped : list of int
        Runs whose drive was clipped to the limits.
    response_events : list of dict
        One per run whose response went over a response limit: ``run``, ``warnings`` and
        ``aborts`` (lists of str).
    levels : ndarray, shape (runs,)
        The fraction of the target each run aimed at (1.0 without a ``ramp``); ``nee_db``
        is against that scaled target.
    history : list of dict
        What the method reported for each update (e.g. simulation passes used).
    gate_events : list of dict
        One per run whose measurement failed the gate at least once and was acquired
        again: ``run``, ``retries``, ``failed`` (what each failed acquisition found).
    reach : Reach, optional
        The drive the model said the target needs against the limits, before run 1
        (:func:`dfid.reach.check`; None without a model or limits).
    """

    drive: np.ndarray
    response: np.ndarray
    error: np.ndarray
    nee_db: np.ndarray
    max_abs_error: np.ndarray
    accepted: np.ndarray
    runs: int
    status: int
    message: str
    relaxations: list[dict] = field(default_factory=list)
    clipped: list[int] = field(default_factory=list)
    response_events: list[dict] = field(default_factory=list)
    levels: np.ndarray = field(default_factory=lambda: np.ones(0))
    history: list[dict] = field(default_factory=list)
    gate_events: list[dict] = field(default_factory=list)
    reach: Reach | None = None

    @property
    def success(self) -> bool:
        return self.status == 0


def slice_mask(slices: Sequence[tuple[float, float]] | None, samples: int, fs: float) -> np.ndarray:
    """Boolean mask ``(samples,)`` of the samples inside any ``(start, stop)`` slice, in s.

    Parameters
    ----------
    slices : sequence of (float, float), optional
        None means the whole record.
    samples : int
    fs : float
    """
    if slices is None:
        return np.ones(samples, bool)
    if len(slices) == 0:
        raise ParameterError("slices is empty: nothing would be adapted (None adapts everything)")
    mask = np.zeros(samples, bool)
    for pair in slices:
        try:
            t0, t1 = (float(v) for v in pair)
        except (TypeError, ValueError):
            raise ParameterError(
                f"each slice must be (start, stop) in seconds, got {pair!r}"
            ) from None
        if not 0 <= t0 < t1 or t0 * fs >= samples:
            raise ParameterError(f"slice {pair} is empty or outside the {samples / fs:g} s record")
        mask[int(round(t0 * fs)) : int(round(t1 * fs))] = True
    return mask
