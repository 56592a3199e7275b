"""The replication loop: play, measure, update, until the response matches the target.
:func:`replicate` checks and runs it (:class:`dfid.replication.Replication`, step by step);
what it returns and warns of is :mod:`dfid.outcome`'s."""

from __future__ import annotations

from collections.abc import Callable, Collection, Sequence

import numpy as np

from .gate import DEFAULT_GATE, MeasurementGate
from .limits import DriveLimits, ResponseLimits
from .metrics import Criterion
from .outcome import (
    ClipWarning,
    ConvergenceWarning,
    LagWarning,
    ReplicationResult,
    ResponseWarning,
    slice_mask,
)
from .replication import Replication
from .rig import Rig, checked_rig
from .threads import one_blas_thread

__all__ = [
    "ClipWarning",
    "ConvergenceWarning",
    "LagWarning",
    "ReplicationResult",
    "ResponseWarning",
    "replicate",
    "slice_mask",
]


@one_blas_thread
def replicate(
    rig: Rig,
    target: object,
    method,
    iterations: int = 50,
    *,
    drive: object | None = None,
    tol_db: float | None = None,
    limits: DriveLimits | None = None,
    clip: bool | str = "updates",
    response_limits: ResponseLimits | None = None,
    gate: MeasurementGate | None = DEFAULT_GATE,
    reject: Collection[int] = (),
    ramp: Sequence[float] | None = None,
    slices: Sequence[tuple[float, float]] | None = None,
    relax: bool = True,
    relax_tol: float = 0.0,
    max_relaxations: int = 8,
    callback: Callable[[int, dict], bool | None] | None = None,
    progress: bool = False,
    stop: Criterion | Callable[[np.ndarray, np.ndarray, float], bool] | None = None,
) -> ReplicationResult:
    """Iterate drives on ``rig`` until its response matches ``target``.

    Each rig run plays a drive, measures, and asks ``method`` for the next drive. Run 0
    plays the initial drive (zeros unless given).

    Parameters
    ----------
    rig : Rig
    target : array_like, shape (samples, n_outputs)
    method : Method
        e.g. :class:`dfid.PTFxLMS`.
    iterations : int
        Rig runs at most, the first included.
    drive : array_like, shape (samples, n_inputs), optional
        Initial drive (default zeros).
    tol_db : float, optional
        Stop once every output's NEE is at or below this (dB).
    limits : DriveLimits, optional
        Limits of this call, joined with the rig's own (its ``limits`` attribute, if it has
        one) by :func:`dfid.limits.intersect`: a drive keeps both, whichever is tighter on
        a channel, so a looser set here never widens the rig's. No drive that breaks them
        is passed to ``rig.run``; ``clip`` clips to the joined set.
    clip : {"updates", True, False}
        What to do with a drive that breaks the limits. ``"updates"`` (the default): clip
        the method's proposals to them (the run is recorded in ``clipped``, and the first
        clip warns), but refuse an initial ``drive`` that breaks them: that is the user's
        drive, not the method's. On a nonlinear rig a Newton or gradient step can ask the
        actuators for more than the target needs on its way there (the 7-post's aero
        loaders, asked for rate where the model mispredicts). ``True`` clips every drive;
        ``False`` raises :class:`~dfid.exceptions.DriveLimitError` for any. Unless
        ``False``, a method with a ``bound`` hook is told the limits, to plan its drives
        within them (:class:`~dfid.NewtonILC`'s ``plan_limits``).
    response_limits : ResponseLimits, optional
        Levels every measured response is checked against. Over a warning level: recorded
        in ``response_events`` (the first warns, ``ResponseWarning``). Over an abort level:
        the run is rejected (the method learns from it and shrinks its step) and the loop
        stops with status 4.
    gate : MeasurementGate, optional
        The checks every measurement passes before the method sees it (non-finite, dead
        or dropped-out channels, a converter at full scale, a latency or a gain that moved
        against the prediction from the last run), and how often a failed one is acquired
        again before :class:`~dfid.exceptions.DaqError`. None: no checks. A replayed run
        (a resumed session's) is not checked again.
    reject : collection of int
        Runs to treat as rejected whatever they measured, without checking their response
        limits: a resumed session's aborted runs, so that its replay takes the decisions the
        campaign took.
    ramp : sequence of float, optional
        A level ramp: run 1 aims at ``ramp[0]`` times the target, run 2 at ``ramp[1]``...,
        every later run at the full target (e.g. ``[0.25, 0.5, 0.75]``). Each level is in
        (0, 1] and none is below the one before. The method sees the scaled target: its
        errors are against it, and at a step up the last accepted run is rescored against
        the new level before the next update. ``tol_db`` and ``stop`` apply at full level.
    slices : sequence of (float, float), optional
        Adapt only within these time intervals (s): the drive outside stays bit for bit as
        it was, and the error outside is not used.
    relax : bool
        Step-size relaxation (thesis 7.2.3): when a run's error energy (within the slices,
        each output's normalised by its target's energy there so that outputs in different
        units count alike) grows by more than ``relax_tol`` (a fraction), halve the method's
        step, discard the run's drive and update again from the previous one.
    relax_tol : float
    max_relaxations : int
        Consecutive rejected runs before giving up (status 2).
    callback : callable, optional
        ``callback(run, info)`` after every rig run; ``info`` holds ``nee_db``,
        ``accepted``, ``clipped`` (the drive played is the clipped proposal), ``aborted``,
        ``level`` (of the ramp), ``response_events`` (this run's, as in the result),
        ``gate`` (this run's gate event, or None), ``reach`` (on run 0, what
        :func:`dfid.reach.check` flagged; else empty), ``drive``, ``response`` (read-only
        arrays). Returning True stops the loop after this run (status 3), e.g. on an
        operator's request. It runs while the method computes the next drive (on a thread of
        its own when there are two cores or more), so it must not change the method.
    progress : bool
        One line per run on stderr.
    stop : Criterion or callable, optional
        A stop criterion on the last accepted response: a :class:`dfid.metrics.Criterion`
        (e.g. pseudo-damage within ±10 % on every channel) or ``stop(response, target, fs)
        -> bool``. Met: status 0.

    Returns
    -------
    ReplicationResult

    Raises
    ------
    DriveLimitError
        The initial drive broke the limits (unless ``clip=True``), a proposal did with
        ``clip=False``, or clipping cannot satisfy a limit (``max_rms``).
    DivergenceError
        The rig's response was not finite (with ``gate=None``; the gate refuses it).
    DaqError
        A measurement failed the gate on every acquisition.
    ParameterError, ShapeError
        The method's model (or inverse) has another sample rate or other channels than
        the rig.

    Warns
    -----
    LagWarning
        The first measured response lags the model's prediction (a DAQ's latency), unless
        the rig says its measurements are ``aligned``.
    ConvergenceWarning
        The budget ended before ``tol_db``.
    ClipWarning
        The first time a proposal is clipped to the limits.
    ReachWarning
        Before run 0, when the model says the target needs a drive beyond the limits
        (:func:`dfid.reach.check`).
    ResponseWarning
        The first time a response goes over a warning level.
    """
    loop = Replication(
        checked_rig(rig),
        method,
        target,
        iterations,
        drive=drive,
        tol_db=tol_db,
        limits=limits,
        clip=clip,
        response_limits=response_limits,
        gate=gate,
        reject=reject,
        ramp=ramp,
        slices=slices,
        relax=relax,
        relax_tol=relax_tol,
        max_relaxations=max_relaxations,
        callback=callback,
        progress=progress,
        stop=stop,
    )
    return loop.run()
