"""An FIR model as a linear operator on whole records, applied by overlap-save FFT blocks.

``G`` maps a drive ``u`` ``(K, M)`` to the model response ``z = Ĝ * u`` truncated to K samples
(the model run from rest), and ``Gᵀ`` is its exact transpose: ``(Gᵀ e)[t, m] = Σ_n Σ_j
ĝ[n, m, j] e[t + j, n]`` with the error zero past the record. ``Gᵀ`` applied to an error is
exactly one pulse-train Fx-LMS pass (thesis eq 4.10) with unit step. With ``wrap`` the
record is one period: convolution and correlation are circular over K samples.

A product costs one forward and one inverse real FFT per channel and block
(:class:`dfid.convolution.BlockFir`): linear in K, nearly independent of the number of taps,
and with a working memory of a few blocks.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ._arrays import as_signal, positive_int
from ._lazy import lazy
from .convolution import BlockFir, WindowedCirculant
from .exceptions import ShapeError
from .models import FirModel

if TYPE_CHECKING:
    import scipy.fft
else:
    scipy = lazy("scipy")

__all__ = ["ModelOperator", "symbol"]


def line_block(n_taps: int, samples: int) -> int:
    """The block length of a per-line operator (a :class:`~dfid.convolution.
    WindowedCirculant`) for a model of ``n_taps``: about 16 model lengths, a power of two,
    at least 1024 and no longer than the record (rounded up to even).

    Parameters
    ----------
    n_taps : int
    samples : int
    """
    return min(max(1024, 1 << int(np.ceil(np.log2(16 * n_taps)))), 2 * -(-samples // 2))


def symbol(taps: np.ndarray, size: int) -> np.ndarray:
    """The model's frequency response on ``size // 2 + 1`` lines of a ``size``-point grid.

    Parameters
    ----------
    taps : ndarray, shape (N, M, Q)
    size : int

    Returns
    -------
    ndarray, shape (size // 2 + 1, N, M), complex
    """
    return np.ascontiguousarray(scipy.fft.rfft(taps, n=size, axis=2).transpose(2, 0, 1))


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
    """

    def __init__(self, model: FirModel, samples: int, *, wrap: bool = False) -> None:
        self.model = model
        self.samples = positive_int(samples, "samples")
        self.wrap = bool(wrap)
        q = model.n_taps
        if self.wrap and q > self.samples:
            raise ShapeError(f"a {q}-tap model does not fit a {self.samples}-sample period")
        self._forward = BlockFir(model.taps.transpose(2, 0, 1), 0, self.samples)
        self._adjoints: dict[bytes, BlockFir] = {}
        self._gram: tuple[float, BlockFir] | None = None  # (shift, its block filter)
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

    def _adjoint(self, weights: np.ndarray | None) -> BlockFir:
        key = b"" if weights is None else np.ascontiguousarray(weights, float).tobytes()
        if key not in self._adjoints:
            taps = self.model.taps if weights is None else self.model.taps * weights[:, :, None]
            # (Gᵀe)[t] = Σ_j ĝ[j]ᵀ e[t + j]: kernel ĝ[Q-1-j]ᵀ with Q - 1 samples of look-ahead.
            kernel = taps[:, :, ::-1].transpose(2, 1, 0)
            self._adjoints = {key: BlockFir(kernel, self.model.n_taps - 1, self.samples)}
        return self._adjoints[key]

    def apply(self, drive: object) -> np.ndarray:
        """``Ĝ u``: the model response to ``drive`` from rest.

        Parameters
        ----------
        drive : array_like, shape (samples, n_inputs)

        Returns
        -------
        ndarray, shape (samples, n_outputs)
        """
        return self._forward(self._check(drive, "drive", self.n_inputs), wrap=self.wrap)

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
        if weights is not None:
            weights = np.broadcast_to(np.asarray(weights, float), (self.n_outputs, self.n_inputs))
            if np.all(weights == weights.flat[0]):
                return self._adjoint(None)(e, wrap=self.wrap) * float(weights.flat[0])
        return self._adjoint(weights)(e, wrap=self.wrap)

    def normal(self, drive: object, shift: float = 0.0) -> np.ndarray:
        """``(ĜᵀĜ + shift I) u``, shape ``(samples, n_inputs)``.

        One block filter by the model's autocorrelation ``R[d] = Σ_j ĝ[j]ᵀ ĝ[j - d]``
        (``M × M`` per lag, ``|d| < Q``), which is ``Ĝᵀ`` of the response continued past the
        record; the last ``Q - 1`` samples then lose what that continuation added. On the
        7 × 12 car it takes half the time of :meth:`apply` then :meth:`adjoint`.

        Parameters
        ----------
        drive : array_like, shape (samples, n_inputs)
        shift : float
            Added on the diagonal (a ridge): in the kernel's zero lag, at no cost.
        """
        u = self._check(drive, "drive", self.n_inputs)
        q = self.model.n_taps
        if q == 1 or (self.wrap and 2 * q - 1 > self.samples):
            out = self.adjoint(self._forward(u, wrap=self.wrap))
            if shift:
                out += shift * u
            return out
        if self._gram is None or self._gram[0] != shift:
            kernel = self._autocorrelation()
            kernel[q - 1] += shift * np.eye(self.n_inputs)
            self._gram = (shift, BlockFir(kernel, q - 1, self.samples))
        out = self._gram[1](u, wrap=self.wrap)
        if not self.wrap:
            tail = min(q - 1, self.samples)
            # The response past the record, from the drive's last Q - 1 samples ...
            v = np.zeros((tail + q - 1, self.n_inputs))
            v[:tail] = u[self.samples - tail :]
            z = self._forward(v)
            z[:tail] = 0.0
            # ... and what the adjoint took from it.
            out[self.samples - tail :] -= self._adjoint(None)(z)[:tail]
        return out

    def _autocorrelation(self) -> np.ndarray:
        """``R[Q - 1 - l]`` for ``l`` in ``[0, 2Q - 1)``, shape ``(2Q - 1, M, M)``: the kernel
        of :meth:`normal` with ``Q - 1`` samples of look-ahead."""
        q = self.model.n_taps
        n = scipy.fft.next_fast_len(2 * q - 1, real=True)
        g = scipy.fft.rfft(self.model.taps, n=n, axis=2)  # (N, M, F)
        gram = np.einsum("nmf,nkf->fmk", g, g.conj())
        r = scipy.fft.irfft(gram, n=n, axis=0)  # r[d mod n] = Σ_j ĝ[j]ᵀ ĝ[j - d]
        lags = np.arange(q - 1, -q, -1)  # d = Q - 1 - l
        return np.ascontiguousarray(r[lags % n])

    def lambda_max(self, fmax: float | None = None) -> float:
        """An upper bound of the largest eigenvalue of ``ĜᵀĜ`` (the squared largest singular
        value of ``Ĝ``); cached. With ``fmax`` (Hz), over the lines up to it only: the bound
        for drives whose content stays below ``fmax``.

        The Toeplitz (or circulant) operator's norm is at most the supremum over frequency of
        its symbol's largest singular value, whatever K, so the bound is the maximum of
        ``σmax(Ĝ(f))²`` on a grid 32 times finer than the taps' resolution, plus 1 % for
        what lies between the lines. A gradient step ``u += μ Ĝᵀ e`` is stable for
        ``0 < μ < 2 / lambda_max``.

        Parameters
        ----------
        fmax : float, optional
            Hz: bound the gain on the lines up to here only.
        """
        if self._lambda_max is None:
            size = max(4096, 1 << int(np.ceil(np.log2(32 * self.model.n_taps))))
            g = symbol(self.model.taps, size)
            gram = np.einsum("fnm,fnk->fmk", g.conj(), g)
            self._largest = np.linalg.eigvalsh(gram)[:, -1]
            self._lambda_max = float(self._largest.max()) * 1.01
        if fmax is None:
            return self._lambda_max
        freqs = np.arange(self._largest.size) * self.model.fs / (2 * (self._largest.size - 1))
        return float(self._largest[freqs <= fmax].max()) * 1.01

    def preconditioner(self, floor: float) -> WindowedCirculant:
        """``(Ĝ(f)ᴴ Ĝ(f) + floor I)⁻¹`` per line, as a windowed block circulant of about 16
        model lengths (:func:`line_block`): symmetric positive definite on any record, an
        approximate inverse of :meth:`normal` with ``shift = floor``.

        Parameters
        ----------
        floor : float
            Added to every line's ``ĜᴴĜ``, > 0.
        """
        size = line_block(self.model.n_taps, self.samples)
        g = symbol(self.model.taps, size)
        normal = np.einsum("fnm,fnk->fmk", g.conj(), g)
        normal += floor * np.eye(self.n_inputs)
        return WindowedCirculant(np.linalg.inv(normal), size)
