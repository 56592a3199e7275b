"""Preconditioned conjugate gradients for a regularized normal equation, stopped as an
inexact Newton step: once the error the model predicts after the step is small enough, or
has stopped falling."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

Operator = Callable[[np.ndarray], np.ndarray]


def inexact_cg(
    normal: Operator,
    precond: Operator,
    b: np.ndarray,
    *,
    tol: float,
    maxiter: int,
    energy: float | None = None,
    reduction: float = 0.0,
    drive: np.ndarray | None = None,
    lam: float = 0.0,
) -> tuple[np.ndarray, int, float, float | None]:
    """Solve ``(ĜᵀĜ + λI) x = b`` by preconditioned CG.

    With ``b = Ĝᵀe`` (or ``Ĝᵀe - λu`` and the ``drive`` u) and ``energy = ‖e‖²`` the solve
    also stops once the model predicts the error ``J(x) = ‖e - Ĝx‖² + λ‖x‖²`` (from the CG
    vectors, ``J = ‖e‖² - bᵀx - xᵀr - 2λuᵀx``) at ``reduction`` times ``‖e‖²``, or when
    ``J`` moved by less than 1 % over the last three iterations (the rest of the error is
    beyond the model's reach: on the 7-post car the last four iterations of a
    0.1 %-over-five rule changed the predicted error by under 0.01 dB and the rig's by
    nothing), whichever comes first.

    Parameters
    ----------
    normal : callable
        ``x ↦ (ĜᵀĜ + λI) x``.
    precond : callable
        An approximation of its inverse, symmetric positive definite.
    b : ndarray, shape (samples, n_inputs)
    tol : float
        Relative residual to stop at.
    maxiter : int
        Iterations at most.
    energy : float, optional
        ``‖e‖²`` of the error behind ``b``.
    reduction : float
        The predicted error to stop at, relative to ``energy``; 0: none.
    drive : ndarray, shape (samples, n_inputs), optional
        The drive ``u`` whose energy ``b`` penalizes.
    lam : float
        λ (with ``drive``).

    Returns
    -------
    x : ndarray, shape (samples, n_inputs)
    iterations : int
    residual : float
        Relative residual reached.
    predicted : float or None
        ``J(x) / ‖e‖²`` (with ``energy``).
    """
    norm_b = np.linalg.norm(b)
    if norm_b == 0:
        return np.zeros_like(b), 0, 0.0, None if energy is None else 1.0
    x = precond(b)
    r = b - normal(x)
    gain = float(np.vdot(b, x)) + float(np.vdot(x, r))  # J(0) - J(x)
    if drive is not None:
        gain += 2 * lam * float(np.vdot(drive, x))
    if gain <= 0:
        # The preconditioner's own solve predicts more error than no step (J(Mb) ≥ J(0)): a
        # circulant far from the record's operator. Start from zero, where J only falls.
        x = np.zeros_like(b)
        r = b.copy()
    z = precond(r)
    p = z.copy()
    rz = float(np.vdot(r, z))
    it = 0
    res = np.linalg.norm(r) / norm_b
    predicted: list[float] = []

    def done() -> bool:
        if energy is None or energy <= 0 or reduction == 0:
            return bool(res <= tol) or it >= maxiter
        # The prediction of every iterate, the last included (it is what the step returns).
        left = energy - float(np.vdot(b, x)) - float(np.vdot(x, r))
        if drive is not None:
            left -= 2 * lam * float(np.vdot(drive, x))
        predicted.append(left / energy)
        if res <= tol or it >= maxiter or predicted[-1] <= reduction:
            return True
        return len(predicted) > 3 and predicted[-4] - predicted[-1] <= 1e-2 * predicted[-1]

    while not done():
        ap = normal(p)
        step = rz / float(np.vdot(p, ap))
        x += step * p
        ap *= step
        r -= ap
        del ap
        res = np.linalg.norm(r) / norm_b
        it += 1
        z = precond(r)
        rz_next = float(np.vdot(r, z))
        p *= rz_next / rz
        p += z
        del z
        rz = rz_next
    return x, it, float(res), (max(predicted[-1], 0.0) if predicted else None)
