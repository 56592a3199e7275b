"""The inexact Newton step's conjugate gradients (dfid.methods.cg) against a dense solve."""

from __future__ import annotations

import numpy as np
import pytest

from dfid.methods.cg import inexact_cg

LAM = 1e-3


@pytest.fixture
def problem():
    """``(GᵀG + λI) x = Gᵀe`` for a random 60 × 40 G acting on (20, 2) drives."""
    rng = np.random.default_rng(5)
    G = rng.standard_normal((60, 40)) * np.linspace(0.05, 3, 40)  # condition about 60
    e = rng.standard_normal(60)
    A = G.T @ G + LAM * np.eye(40)

    def normal(x):
        return (A @ x.ravel()).reshape(x.shape)

    b = (G.T @ e).reshape(20, 2)
    return G, e, A, normal, b


def _J(G, e, x):
    """The error the model predicts after the step, relative: ‖e - Gx‖² + λ‖x‖² over ‖e‖²."""
    return (np.sum((e - G @ x.ravel()) ** 2) + LAM * np.sum(x**2)) / np.sum(e**2)


def test_it_solves_the_normal_equation_and_predicts_the_error_it_leaves(problem):
    G, e, A, normal, b = problem
    diag = np.diag(A).reshape(20, 2)
    x, iterations, residual, _ = inexact_cg(normal, lambda r: r / diag, b, tol=1e-12, maxiter=200)
    np.testing.assert_allclose(x.ravel(), np.linalg.solve(A, b.ravel()), rtol=0, atol=1e-9)
    assert residual <= 1e-12 and 0 < iterations <= 200
    # Stopped as an inexact Newton step, the error it predicts is that of the step it returns.
    for reduction in (0.5, 0.35, 1e-9):
        x, _, _, predicted = inexact_cg(
            normal,
            lambda r: r / diag,
            b,
            tol=1e-12,
            maxiter=200,
            energy=float(e @ e),
            reduction=reduction,
        )
        assert predicted == pytest.approx(_J(G, e, x), rel=1e-9)


@pytest.mark.parametrize("maxiter", [1, 2, 3, 8])
def test_a_preconditioner_whose_own_step_is_worse_than_none_is_not_the_start(problem, maxiter):
    """A preconditioner 1000× too strong predicts far more error than no step at all; CG
    from it used to stop (stalled, or out of iterations) with the model predicting the run
    to be worse than the last, +24 dB on a 6 × 6 road rig. From zero, every iterate predicts
    no more error than none."""
    G, e, A, normal, b = problem
    diag = np.diag(A).reshape(20, 2)

    def strong(r):
        return 1e3 * r / diag

    assert _J(G, e, strong(b)) > 1  # the start refused
    x, _, _, predicted = inexact_cg(
        normal, strong, b, tol=1e-12, maxiter=maxiter, energy=float(e @ e), reduction=1e-9
    )
    assert predicted == pytest.approx(_J(G, e, x), rel=1e-9)
    assert predicted < 1
    solved = inexact_cg(normal, strong, b, tol=1e-12, maxiter=400)[0]
    np.testing.assert_allclose(solved.ravel(), np.linalg.solve(A, b.ravel()), atol=1e-9)
