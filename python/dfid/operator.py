"""An FIR model as a linear operator on whole records, applied by FFT.

``G`` maps a drive ``u`` ``(K, M)`` to the model response ``z = Ĝ * u`` truncated to K samples
(the model run from rest), and ``Gᵀ`` is its exact transpose: ``(Gᵀ e)[t, m] = Σ_n Σ_j
ĝ[n, m, j] e[t + j, n]`` with the error zero past the record. ``Gᵀ`` applied to an error is
exactly one pulse-train Fx-LMS pass (thesis eq 4.10) with unit step. With ``wrap`` the
record is one period: convolution and correlation are circular over K samples.

The model spectrum is computed once per record length, so a product costs one forward and
one inverse real FFT per channel: O(K log K), nearly independent of the number of taps.
"""

from __future__ import annotations

import numpy as np
import scipy.fft

from ._arrays import as_signal, positive_int
from .exceptions import ShapeError
from .ident import FirModel

__all__ = ["ModelOperator"]


class ModelOperator:
    """The Toeplitz (or circulant) operator of ``model`` over records of ``samples``.

    Parameters
    ----------
    model : FirModel
        Taps ``(N, M, Q)``.
    samples : int
        Record length K.
    wrap : bool
        Circular over K samples instead of linear with the record starting from rest.
    workers : int, optional
        Threads for scipy.fft.
    """

    def __init__(
        self, model: FirModel, samples: int, *, wrap: bool = False, workers: int | None = None
    ) -> None:
        self.model = model
        self.samples = positive_int(samples, "samples")
        self.wrap = bool(wrap)
        self.workers = workers
        q = model.n_taps
        if self.wrap:
            if q > self.samples:
                raise ShapeError(f"a {q}-tap model does not fit a {self.samples}-sample period")
            self.length = self.samples
        else:
            self.length = scipy.fft.next_fast_len(self.samples + q - 1, real=True)
        # (F, N, M)
        self.spectrum = scipy.fft.rfft(model.taps, n=self.length, axis=2).transpose(2, 0, 1)
        self._lambda_max: float | None = None

    @property
    def n_inputs(self) -> int:
        return self.model.n_inputs

    @property
    def n_outputs(self) -> int:
        return self.model.n_outputs

    def _check(self, x: object, name: str, channels: int) -> np.ndarray:
        x = as_signal(x, name, channels)
        if x.shape[0] != self.samples:
            raise ShapeError(
                f"{name} has {x.shape[0]} samples but the operator is for {self.samples}"
            )
        return x

    def apply(self, drive: object) -> np.ndarray:
        """``Ĝ u``: the model response to ``drive`` from rest.

        Parameters
        ----------
        drive : array_like, shape (samples, n_inputs)

        Returns
        -------
        ndarray, shape (samples, n_outputs)
        """
        u = self._check(drive, "drive", self.n_inputs)
        U = scipy.fft.rfft(u, n=self.length, axis=0, workers=self.workers)
        Z = np.einsum("fnm,fm->fn", self.spectrum, U)
        return scipy.fft.irfft(Z, n=self.length, axis=0, workers=self.workers)[: self.samples]

    def adjoint(self, error: object, weights: np.ndarray | None = None) -> np.ndarray:
        """``Ĝᵀ e``: the correlation of the error with the model (one PT-Fx-LMS pass per unit step).

        Parameters
        ----------
        error : array_like, shape (samples, n_outputs)
        weights : ndarray, shape (n_outputs, n_inputs), optional
            A step per path (eq 6.1): returns ``Σ_n weights[n, m] (ĝ_nm ⋆ e_n)``.

        Returns
        -------
        ndarray, shape (samples, n_inputs)
        """
        e = self._check(error, "error", self.n_outputs)
        E = scipy.fft.rfft(e, n=self.length, axis=0, workers=self.workers)
        spec = self.spectrum if weights is None else self.spectrum * weights[None]
        W = np.einsum("fnm,fn->fm", spec.conj(), E)
        return scipy.fft.irfft(W, n=self.length, axis=0, workers=self.workers)[: self.samples]

    def normal(self, drive: object) -> np.ndarray:
        """``ĜᵀĜ u``, shape ``(samples, n_inputs)``.

        Parameters
        ----------
        drive : array_like, shape (samples, n_inputs)
        """
        return self.adjoint(self.apply(drive))

    def lambda_max(self, *, iterations: int = 60, seed: int = 0) -> float:
        """Largest eigenvalue of ``ĜᵀĜ`` (the squared largest singular value of ``Ĝ``), by
        power iteration from a seeded random start; cached.

        A gradient step ``u += μ Ĝᵀ e`` is stable for ``0 < μ < 2 / lambda_max``.

        Parameters
        ----------
        iterations : int
        seed : int
        """
        if self._lambda_max is None:
            rng = np.random.default_rng(seed)
            v = rng.standard_normal((self.samples, self.n_inputs))
            v /= np.linalg.norm(v)
            lam = 0.0
            for _ in range(positive_int(iterations, "iterations")):
                w = self.normal(v)
                lam_next = float(np.vdot(v, w))
                norm = np.linalg.norm(w)
                if norm == 0:
                    break
                v = w / norm
                if abs(lam_next - lam) <= 1e-10 * abs(lam_next):
                    lam = lam_next
                    break
                lam = lam_next
            # Rayleigh quotients approach λmax from below: add a small margin for what is left.
            self._lambda_max = lam * 1.01
        return self._lambda_max
