"""A drive planned within the drive limits: the proposal clipped to the nearest drive within
them, then what the clip took away given back, through the model, on the samples it left
free."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ..limits import DriveLimits

#: Solves per update that planning within the limits adds at most. On two 60 s 7-post road
#: loads a second and third changed neither the predicted nor the measured error, at 1.4
#: times the computing per update of one.
PLAN_PASSES = 1


def within(
    limits: DriveLimits,
    fs: float,
    proposal: np.ndarray,
    predicted: Callable[[np.ndarray], float],
    give_back: Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, int]],
) -> tuple[np.ndarray, dict]:
    """``proposal`` within ``limits``, with the error the model predicts kept low.

    Clipped (the nearest drive within them), then ``give_back`` solves over the samples the
    clip left free for what it can of the response the clip took away, and the sum is
    clipped again, up to :data:`PLAN_PASSES` times; of these, the drive whose predicted
    error is least is returned.

    Parameters
    ----------
    limits : DriveLimits
    fs : float
        Hz.
    proposal : ndarray, shape (samples, n_inputs)
        Over the limits.
    predicted : callable
        A drive ↦ the error energy the model predicts it leaves.
    give_back : callable
        ``(removed, free)`` ↦ ``(x, iterations)``: the drive change, zero where ``free``
        is False, whose response through the model is nearest that of ``removed``.

    Returns
    -------
    drive : ndarray, shape (samples, n_inputs)
    record : dict
        ``clip_db`` and ``limits_db``, the clipped and the planned drive's predicted error
        against the proposal's (dB), and ``plan_iterations``.
    """
    wanted, candidate = proposal, limits.clip(proposal, fs)
    best, least = candidate, predicted(candidate)
    clip_only, unbounded = least, predicted(proposal)
    free = np.ones(proposal.shape, bool)
    spent = 0
    for _ in range(PLAN_PASSES):
        free &= candidate == wanted
        if not free.any():
            break
        back, iterations = give_back(wanted - candidate, free)
        spent += iterations
        back += candidate
        wanted = back
        candidate = limits.clip(wanted, fs)
        now = predicted(candidate)
        if now < least:
            best, least = candidate, now
        if not limits.violations(wanted, fs):
            break

    def db(energy: float) -> float:
        return float(10 * np.log10(max(energy, 1e-300) / max(unbounded, 1e-300)))

    return best, {"clip_db": db(clip_only), "limits_db": db(least), "plan_iterations": spent}
