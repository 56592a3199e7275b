"""Multichannel FIR filtering and correlation of long records by overlap-save FFT blocks.

Every product here walks the record in blocks of a few filter lengths, a group of blocks per
FFT call, so its cost is linear in the record length and its working memory is a few
megabytes whatever the length: never one whole-record spectrum per channel or path.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np

from . import threads
from ._lazy import lazy
from .exceptions import ShapeError

if TYPE_CHECKING:
    import scipy.fft
else:
    scipy = lazy("scipy")

__all__ = ["BlockFir", "WindowedCirculant", "block_size", "correlations"]

# Bytes of complex spectra one group of blocks may hold: a few L2 caches' worth, on each core.
_GROUP_BYTES = 4 << 20


def block_size(length: int, samples: int) -> int:
    """The FFT size for a ``length``-tap filter over ``samples``: about 8 filter lengths
    (88 % of each block is output), never more than one block covering the whole record.

    Parameters
    ----------
    length : int
        Filter length L.
    samples : int
        Record length K.
    """
    whole = scipy.fft.next_fast_len(samples + length - 1, real=True)
    return min(max(1024, 1 << int(np.ceil(np.log2(8 * length)))), whole)


def _on_the_cores(run: Callable[[range, int], None], groups: range) -> None:
    """``run(share, fft_workers)`` over contiguous shares of ``groups``, one per core (each
    share's FFTs on one thread), or over all of them here when there is one core. Every
    group is the same computation on any number of cores, so the result is too; BLAS is on
    one thread throughout."""
    n = min(threads.cores(), len(groups))
    with threads.blas_limit():
        if n <= 1:
            run(groups, threads.fft_workers())
            return
        bounds = [len(groups) * i // n for i in range(n + 1)]
        shares = [groups[a:b] for a, b in zip(bounds, bounds[1:], strict=False)]
        threads.map_channels(lambda i: run(shares[i], 1), n)


def _frames(x: np.ndarray, first: int, step: int, count: int, size: int, wrap: bool = False):
    """``count`` windows of ``size`` samples of ``x`` ``(K, M)``, the i-th starting at
    ``first + i step``, shape ``(count, size, M)``, with ``x`` zero outside ``[0, K)`` (or with
    ``wrap`` periodic). Windows inside the record are a read-only view of it, no copy.

    Parameters
    ----------
    x : ndarray, shape (samples, M)
    first, step, count, size : int
        Samples.
    wrap : bool
    """
    k = x.shape[0]
    last = first + (count - 1) * step + size
    if first >= 0 and last <= k and x.flags.c_contiguous:
        return np.lib.stride_tricks.as_strided(
            x[first:],
            shape=(count, size, x.shape[1]),
            strides=(step * x.strides[0], *x.strides),
            writeable=False,
        )
    idx = first + step * np.arange(count)[:, None] + np.arange(size)[None, :]
    if wrap:
        return x[idx % k]
    inside = (idx >= 0) & (idx < k)
    seg = x[np.clip(idx, 0, k - 1)]
    if not inside.all():
        seg[~inside] = 0.0
    return seg


class BlockFir:
    """``y[t] = Σ_{j=0}^{L-1} h[j] x[t + shift - j]`` for ``t`` in ``[0, K)``: a bank of FIR
    filters (non-causal by ``shift`` samples) applied by overlap-save blocks.

    The input is zero outside the record, or with ``wrap`` periodic over it (circular
    convolution over K samples).

    Parameters
    ----------
    kernel : ndarray, shape (L, n_out, n_in)
        ``kernel[j]`` maps input channels to output channels at delay ``j - shift``. A
        ``(L, 1, 1)`` kernel filters every channel of any input alike.
    shift : int
        Samples of look-ahead, in ``[0, L)``.
    samples : int
        Record length K the FFT size is chosen for.
    """

    def __init__(self, kernel: np.ndarray, shift: int, samples: int) -> None:
        kernel = np.asarray(kernel, dtype=np.float64)
        if kernel.ndim != 3:
            raise ShapeError(f"kernel must be (L, n_out, n_in), got shape {kernel.shape}")
        self.length, self.n_out, self.n_in = kernel.shape
        if not 0 <= shift < self.length:
            raise ShapeError(f"shift must be in [0, {self.length}), got {shift}")
        self.shift = int(shift)
        self.size = block_size(self.length, int(samples))
        self.step = self.size - self.length + 1
        # (F, n_out, n_in), C-contiguous for the batched products.
        self.spectrum = np.ascontiguousarray(
            scipy.fft.rfft(kernel, n=self.size, axis=0, workers=threads.fft_workers())
        )

    def __call__(self, x: np.ndarray, *, wrap: bool = False) -> np.ndarray:
        """Filter ``x`` ``(K, n_in)`` into ``(K, n_out)``.

        Parameters
        ----------
        x : ndarray, shape (samples, n_in)
            Any number of channels for a ``(L, 1, 1)`` kernel (``n_out`` is then theirs).
        wrap : bool
            Periodic input (circular over the record).
        """
        alike = self.n_in == self.n_out == 1
        if x.ndim != 2 or (x.shape[1] != self.n_in and not alike):
            raise ShapeError(f"input must be (samples, {self.n_in}), got shape {x.shape}")
        k, n_out = x.shape[0], (x.shape[1] if alike else self.n_out)
        if wrap and self.length > k:
            raise ShapeError(f"a {self.length}-tap filter does not fit a {k}-sample period")
        blocks = -(-k // self.step)
        freq = self.spectrum.shape[0]
        group = max(1, _GROUP_BYTES // (16 * freq * max(x.shape[1], n_out)))
        y = np.empty((k, n_out))
        line = self.spectrum[None, :, :, 0]  # (1, F, 1): one filter for every channel

        def run(firsts: range, workers: int) -> None:
            for first in firsts:
                if threads.stopping():
                    return
                count = min(group, blocks - first)
                start = first * self.step + self.shift - (self.length - 1)
                seg = _frames(x, start, self.step, count, self.size, wrap)
                X = scipy.fft.rfft(seg, axis=1, workers=workers)
                if alike:
                    X *= line
                    out = scipy.fft.irfft(X, n=self.size, axis=1, workers=workers)
                    valid = out[:, self.length - 1 :].reshape(-1, n_out)
                else:
                    # Per line: (n_out, n_in) @ (n_in, count).
                    Y = self.spectrum @ X.transpose(1, 2, 0)
                    out = scipy.fft.irfft(Y, n=self.size, axis=0, workers=workers)
                    # (size, n_out, count): the last `step` samples of each block are valid.
                    valid = out[self.length - 1 :].transpose(2, 0, 1).reshape(-1, n_out)
                t0 = first * self.step
                n = min(count * self.step, k - t0)
                y[t0 : t0 + n] = valid[:n]

        _on_the_cores(run, range(0, blocks, group))
        return y


class WindowedCirculant:
    """``Σ_b W_bᵀ C W_b``: each half-overlapping block of ``size`` samples, tapered by a sine
    window ``w`` (the ``w²`` of neighbouring blocks sum to 1), filtered circularly by the
    matrix spectrum ``C(f)``, tapered again and overlap-added.

    With ``C(f)`` Hermitian positive definite on every line, the operator is symmetric
    positive definite on any record (its quadratic form is a sum of the blocks' positive
    forms, and the windows cover every sample): a preconditioner for conjugate gradients
    that acts like the circulant of ``C`` locally and costs two short FFTs per block.

    Parameters
    ----------
    spectrum : ndarray, shape (size // 2 + 1, M, M), complex
        ``C(f)`` on the ``size``-point grid; ``(size // 2 + 1, 1, 1)`` is ``c(f) I`` for
        any number of channels.
    size : int
        Block length, even.
    """

    def __init__(self, spectrum: np.ndarray, size: int) -> None:
        self.size = int(size)
        if self.size % 2 or spectrum.shape[0] != self.size // 2 + 1:
            raise ShapeError(f"a spectrum of {spectrum.shape[0]} lines is not for {size} samples")
        self.spectrum = np.ascontiguousarray(spectrum)
        self.channels = spectrum.shape[1]
        self.window = np.sin(np.pi * (np.arange(self.size) + 0.5) / self.size)

    def __call__(self, x: np.ndarray) -> np.ndarray:
        """Apply to ``x`` ``(K, M)``.

        Parameters
        ----------
        x : ndarray, shape (samples, M)
        """
        k, m = x.shape
        alike = self.channels == 1
        if m != self.channels and not alike:
            raise ShapeError(f"input must be (samples, {self.channels}), got shape {x.shape}")
        hop = self.size // 2
        blocks = -(-k // hop) + 1  # block b covers [(b - 1) hop, (b + 1) hop)
        freq = self.spectrum.shape[0]
        group = max(1, _GROUP_BYTES // (16 * freq * m))
        # The output by hops, from hop -1: room for the blocks that overhang the ends.
        y = np.zeros((blocks + 1, hop, m))
        # Where a share of the groups starts, its first hop (which the share before also
        # adds to) is summed apart and added after: two terms, so in any order the same.
        seams: dict[int, np.ndarray] = {}
        win = self.window[None, :, None]

        def run(firsts: range, workers: int) -> None:
            for first in firsts:
                if threads.stopping():
                    return
                count = min(group, blocks - first)
                seg = _frames(x, (first - 1) * hop, hop, count, self.size) * win
                X = scipy.fft.rfft(seg, axis=1, workers=workers)
                del seg
                if alike:
                    X *= self.spectrum[None, :, :, 0]
                    out = scipy.fft.irfft(X, n=self.size, axis=1, workers=workers)
                else:
                    Y = self.spectrum @ X.transpose(1, 2, 0)  # (F, M, count)
                    out = scipy.fft.irfft(Y, n=self.size, axis=0, workers=workers)
                    out = out.transpose(2, 0, 1)
                out *= win
                if first == firsts.start and first > 0:
                    seams[first] = out[0, :hop].copy()
                    y[first + 1 : first + count] += out[1:, :hop]
                else:
                    y[first : first + count] += out[:, :hop]
                y[first + 1 : first + count + 1] += out[:, hop:]

        _on_the_cores(run, range(0, blocks, group))
        for first, seam in seams.items():
            y[first] += seam
        return y.reshape(-1, m)[hop : hop + k]


def correlations(
    a: np.ndarray | tuple[np.ndarray, ...], b: np.ndarray, lags: int, *, block: int | None = None
) -> np.ndarray:
    """``r[s, i, j] = Σ_t a[t, i] b[t - s, j]`` for ``s`` in ``[0, lags)``, both records zero
    outside ``[0, K)``: the lagged cross-correlations of every channel pair, accumulated
    block by block in the frequency domain (one inverse FFT at the end).

    Parameters
    ----------
    a : ndarray, shape (samples, n_a), or a tuple of them
        A tuple is taken as its records side by side (its channels in order), without a
        copy of them all.
    b : ndarray, shape (samples, n_b)
    lags : int
    block : int, optional
        FFT size; default from :func:`block_size`.

    Returns
    -------
    ndarray, shape (lags, n_a, n_b)
    """
    parts = a if isinstance(a, tuple) else (a,)
    k = b.shape[0]
    if any(part.shape[0] != k for part in parts):
        lengths = ", ".join(str(part.shape[0]) for part in (*parts, b))
        raise ShapeError(f"the records have {lengths} samples")
    size = block_size(lags, k) if block is None else int(block)
    step = size - lags + 1
    blocks = -(-k // step)
    freq = size // 2 + 1
    na, nb = sum(part.shape[1] for part in parts), b.shape[1]
    group = max(1, _GROUP_BYTES // (16 * freq * max(na, nb)))
    acc = np.zeros((freq, na, nb), complex)
    workers = threads.fft_workers()
    with threads.blas_limit():
        for first in range(0, blocks, group):
            count = min(group, blocks - first)
            t0 = first * step
            # a over [t0, t0 + step), zero-padded; b over [t0 - lags + 1, t0 + step).
            seg_a = [_frames(part, t0, step, count, step) for part in parts]
            A = scipy.fft.rfft(
                seg_a[0] if len(seg_a) == 1 else np.concatenate(seg_a, axis=2),
                n=size,
                axis=1,
                workers=workers,
            )
            del seg_a
            seg_b = _frames(b, t0 - (lags - 1), step, count, size)
            B = scipy.fft.rfft(seg_b, axis=1, workers=workers)
            # Σ over the group's blocks of conj(A[f, i]) B[f, j], per line.
            acc += np.conj(A.transpose(1, 2, 0)) @ B.transpose(1, 0, 2)
    # IFFT(conj(A) B)[m] = Σ_τ a[τ] b[τ + m]: lag s sits at m = lags - 1 - s.
    r = scipy.fft.irfft(acc, n=size, axis=0, workers=workers)
    return np.ascontiguousarray(r[lags - 1 :: -1][:lags])
