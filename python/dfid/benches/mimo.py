"""A random stable MIMO plant as a rig: the matrix's 6 × 6 and the tests' MIMO cases."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .._arrays import positive_int, rng_from
from .._lazy import lazy
from ..exceptions import ParameterError
from ..plants import Plant
from ..rig import SimulatedRig
from .springs import FS

if TYPE_CHECKING:
    import scipy.linalg
else:
    scipy = lazy("scipy")


def random_mimo(
    n_outputs: int,
    n_inputs: int,
    order: int,
    seed: int | np.random.Generator | None = 0,
    *,
    minimum_phase: bool = True,
    pole_radius: tuple[float, float] = (0.3, 0.8),
    zero_radius: tuple[float, float] = (0.1, 0.7),
    fs: float = FS,
) -> SimulatedRig:
    """A random stable discrete MIMO plant, what MATLAB's ``drss`` gave the thesis (6.3),
    with guarantees instead of a search.

    Construction: A is block diagonal in real modal form with poles drawn in the annulus
    ``pole_radius`` (complex pairs, plus one real pole when ``order`` is odd), so it is stable
    with ``max |pole| ≤ pole_radius[1]``; B is Gaussian and redrawn until (A, B) passes the
    PBH controllability test. With ``minimum_phase`` the leading square ``s x s`` block
    (``s = min(n_outputs, n_inputs)``) gets an invertible D_s and ``C_s = D_s K`` where K places
    the eigenvalues of ``A - B_s K`` (the transmission zeros) at random points with radius in
    ``zero_radius``; a tall or wide plant's transmission zeros are a subset of that block's, so
    the whole plant is minimum phase. Without it, C and D are Gaussian.

    Parameters
    ----------
    n_outputs, n_inputs, order : int
        Sensors N, actuators M and states.
    seed : int or numpy.random.Generator, optional
    minimum_phase : bool
        Place the transmission zeros inside the unit circle (a stable inverse exists).
    pole_radius : (float, float)
        Range of pole radii, ``0 ≤ low ≤ high < 1``; the high end bounds the FIR length.
    zero_radius : (float, float)
        Range of the transmission zeros' radii when ``minimum_phase``.
    fs : float
        Sample rate in Hz.

    Returns
    -------
    SimulatedRig
        Its plant's ``A, B, C, D`` are the matrices.
    """
    n_outputs = positive_int(n_outputs, "n_outputs")
    n_inputs = positive_int(n_inputs, "n_inputs")
    order = positive_int(order, "order")
    lo, hi = (float(r) for r in pole_radius)
    if not 0 <= lo <= hi < 1:
        raise ParameterError(f"pole_radius must satisfy 0 ≤ low ≤ high < 1, got {pole_radius}")
    zlo, zhi = (float(r) for r in zero_radius)
    if not 0 <= zlo <= zhi < 1:
        raise ParameterError(f"zero_radius must satisfy 0 ≤ low ≤ high < 1, got {zero_radius}")
    rng = rng_from(seed)

    def conjugate_set(k: int, r_lo: float, r_hi: float) -> np.ndarray:
        """k points, in conjugate pairs (plus a real one if k is odd), distinct."""
        pairs = k // 2
        r = rng.uniform(r_lo, r_hi, pairs)
        th = rng.uniform(0.15, np.pi - 0.15, pairs)
        pts = [*(r * np.exp(1j * th)), *(r * np.exp(-1j * th))]
        if k % 2:
            pts.append(rng.uniform(r_lo, r_hi) * rng.choice([-1.0, 1.0]))
        return np.array(pts)

    poles = conjugate_set(order, lo, hi)
    A = np.zeros((order, order))
    i = 0
    for p in poles[: order // 2]:
        A[i : i + 2, i : i + 2] = [[p.real, p.imag], [-p.imag, p.real]]
        i += 2
    if order % 2:
        A[-1, -1] = poles[-1].real
    for _ in range(100):
        B = rng.standard_normal((order, n_inputs))
        if _controllable(A, B):
            break
    else:  # pragma: no cover - probability zero
        raise ParameterError("could not draw a controllable B; try another seed")
    C = rng.standard_normal((n_outputs, order))
    D = rng.standard_normal((n_outputs, n_inputs))
    if minimum_phase:
        # The square corner of s inputs and outputs carries the zeros (at most the order).
        s = min(n_outputs, n_inputs, order)
        Ds = rng.standard_normal((s, s)) + 2.0 * np.eye(s)
        zeros = conjugate_set(order, zlo, zhi)
        Bs = B[:, :s]
        if s < order:
            K = scipy.signal.place_poles(A, Bs, zeros, method="YT").gain_matrix
        else:  # square B_s: A - B_s K = Z for any Z with the chosen eigenvalues
            K = np.linalg.solve(Bs, A - _real_modal(zeros))
        C[:s] = Ds @ K
        D[:s, :s] = Ds
    plant = Plant.discrete(A, B, C, D, fs=fs)
    return SimulatedRig(plant, name=f"random MIMO {n_outputs}x{n_inputs} order {order}")


def _real_modal(points: np.ndarray) -> np.ndarray:
    n = len(points)
    Z = np.zeros((n, n))
    i = 0
    for p in points[: n // 2]:
        Z[i : i + 2, i : i + 2] = [[p.real, p.imag], [-p.imag, p.real]]
        i += 2
    if n % 2:
        Z[-1, -1] = points[-1].real
    return Z


def _controllable(A: np.ndarray, B: np.ndarray) -> bool:
    """PBH test: rank [A - λI, B] = n at every eigenvalue λ of A."""
    n = A.shape[0]
    for lam in np.linalg.eigvals(A):
        M = np.hstack([A - lam * np.eye(n), B])
        if np.linalg.matrix_rank(M, tol=1e-9 * max(1.0, np.abs(M).max())) < n:
            return False
    return True
