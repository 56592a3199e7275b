"""The model types: banks of FIR filters, frequency responses with coherence, discrete
state-space models and SISO transfer functions."""

from __future__ import annotations

import io
import os
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Literal, overload

import numpy as np

from . import _core
from ._arrays import as_float_array, as_signal, positive_float, positive_int
from ._lazy import lazy
from .convolution import BlockFir
from .exceptions import ShapeError
from .io import read_arrays
from .metrics import nee
from .plants import Plant

if TYPE_CHECKING:
    import scipy.signal
else:
    scipy = lazy("scipy")

__all__ = [
    "FirModel",
    "Frf",
    "StateSpace",
    "TransferFunction",
]


# From this many taps on, FIR banks are applied by FFT blocks rather than in direct form.
FFT_TAPS = 64


_HISTORIES = ("nee_history", "prior_nee_history")  # an LMS fit's, in its NPZ file


@dataclass
class FirModel:
    """A bank of FIR filters: output n responds to input m through ``taps[n, m, :]``.

    Parameters
    ----------
    taps : ndarray, shape (n_outputs, n_inputs, n_taps)
        Impulse responses in output units per input unit, tap q at delay q / fs.
    fs : float
        Sample rate in Hz.
    nee_history : ndarray, shape (passes, n_outputs), optional
        For LMS fits: the NEE (eq 2.51, linear ratio) of the model frozen at the end of each
        pass, run over the identification record from rest.
    prior_nee_history : ndarray, shape (passes, n_outputs), optional
        For LMS fits: the NEE of the a-priori output while the weights adapt. Lower than
        ``nee_history`` on a nonlinear plant, because moving weights track it locally.
    """

    taps: np.ndarray
    fs: float
    nee_history: np.ndarray | None = field(default=None, repr=False)
    prior_nee_history: np.ndarray | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        self.taps = as_float_array(self.taps, "taps", 3)
        self.fs = positive_float(self.fs, "fs")

    def npz(self, *, histories: bool = True) -> bytes:
        """The model as an NPZ file's bytes, the one format dfid writes a FIR model in (a
        session's ``model.npz``, a ``[model] file``): ``taps`` ``(outputs, inputs, taps)``,
        ``fs`` (Hz) and, with ``histories``, an LMS fit's ``nee_history`` and
        ``prior_nee_history``. :meth:`read_npz` reads it back.

        Parameters
        ----------
        histories : bool
        """
        arrays: dict[str, Any] = {"taps": self.taps, "fs": np.float64(self.fs)}
        for key in _HISTORIES if histories else ():
            if (value := getattr(self, key)) is not None:
                arrays[key] = value
        buf = io.BytesIO()
        np.savez(buf, **arrays)
        return buf.getvalue()

    @classmethod
    def read_npz(cls, path: str | os.PathLike) -> FirModel:
        """A model from an NPZ file of :meth:`npz`'s layout, read bounded and never
        unpickled; histories it does not hold stay None.

        Parameters
        ----------
        path : path

        Raises
        ------
        FileFormatError
            Not such a file.
        ShapeError, ParameterError
            Its ``taps`` are not 3-D, or its ``fs`` is not a positive rate.
        """
        arrays = read_arrays(path, ("taps", "fs"), optional=_HISTORIES)
        fs = float(arrays.pop("fs"))
        return cls(arrays.pop("taps"), fs, **arrays)

    @property
    def n_outputs(self) -> int:
        return self.taps.shape[0]

    @property
    def n_inputs(self) -> int:
        return self.taps.shape[1]

    @property
    def n_taps(self) -> int:
        return self.taps.shape[2]

    @overload
    def simulate(
        self, drive: object, zi: object | None = None, *, return_state: Literal[False] = False
    ) -> np.ndarray: ...

    @overload
    def simulate(
        self, drive: object, zi: object | None = None, *, return_state: Literal[True]
    ) -> tuple[np.ndarray, np.ndarray]: ...

    def simulate(
        self, drive: object, zi: object | None = None, *, return_state: bool = False
    ) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
        """Filter ``drive`` ``(samples, n_inputs)`` through the bank, from rest or from ``zi``.

        Banks of ``FFT_TAPS`` taps or more are applied by overlap-save FFT blocks
        (:class:`dfid.convolution.BlockFir`), shorter ones in direct form in Rust; the two
        agree to rounding (~1e-13 relative).

        Parameters
        ----------
        drive : array_like, shape (samples, n_inputs)
        zi : array_like, shape (n_taps - 1, n_inputs), optional
            The input samples that preceded ``drive``, oldest first (zeros: from rest).
        return_state : bool
            Also return ``zf``, the ``zi`` for the record that follows.

        Returns
        -------
        y : ndarray, shape (samples, n_outputs)
        zf : ndarray, shape (n_taps - 1, n_inputs)
            Only with ``return_state``.
        """
        u = as_signal(drive, "drive", self.n_inputs)
        q = self.n_taps
        if zi is not None:
            zi = as_float_array(zi, "zi", 2) if q > 1 else np.zeros((0, self.n_inputs))
            if zi.shape != (q - 1, self.n_inputs):
                raise ShapeError(f"zi must have shape {(q - 1, self.n_inputs)}, got {zi.shape}")
        if q < FFT_TAPS:
            y, zf = _core.fir_apply(self.taps, u, zi)
            return (y, zf) if return_state else y
        x = u if zi is None else np.concatenate([zi, u])
        y = BlockFir(self.taps.transpose(2, 0, 1), 0, x.shape[0])(x)[x.shape[0] - u.shape[0] :]
        if not return_state:
            return y
        tail = x[-(q - 1) :]
        zf = np.concatenate([np.zeros((q - 1 - tail.shape[0], self.n_inputs)), tail])
        return y, zf

    def frf(self, freqs: object) -> np.ndarray:
        """Frequency response ``H(f) = Σ_q taps[..., q] e^{-j 2π f q / fs}`` (eq 2.30).

        Parameters
        ----------
        freqs : array_like, shape (F,)
            Frequencies in Hz.

        Returns
        -------
        ndarray, shape (F, n_outputs, n_inputs), complex
        """
        f = as_float_array(freqs, "freqs", 1)
        n = _dft_length(f, self.fs)
        if n is None:
            return _frf_direct(self.taps, f / self.fs)
        # Lines on the grid k fs / n: one real FFT of n points per path, the taps folded
        # modulo n when there are more (e^{-j 2π k q / n} has period n in q); H(-f) = conj H(f).
        k = np.rint(f * n / self.fs).astype(np.int64) % n
        upper = k > n // 2
        index = np.where(upper, n - k, k)
        q = self.n_taps
        H = np.empty((f.size, self.n_outputs, self.n_inputs), complex)
        for i in range(self.n_outputs):
            for j in range(self.n_inputs):
                h = self.taps[i, j]
                if q > n:
                    h = np.pad(h, (0, -q % n)).reshape(-1, n).sum(axis=0)
                line = np.fft.rfft(h, n=n)[index]
                H[:, i, j] = np.where(upper, line.conj(), line)
        return H

    def nee(self, drive: object, response: object) -> np.ndarray:
        """NEE (eq 2.51, linear ratio) of the model output against ``response``, per output.

        Parameters
        ----------
        drive : array_like, shape (samples, n_inputs)
        response : array_like, shape (samples, n_outputs)

        Returns
        -------
        ndarray, shape (n_outputs,)
        """
        y = as_signal(response, "response", self.n_outputs)
        return nee(y - self.simulate(drive), y)


# The longest DFT grid FirModel.frf evaluates its lines on by FFT; beyond it, directly.
_MAX_DFT = 1 << 23
# Complex exponentials per block of the direct evaluation (64 MB).
_DIRECT_BLOCK = 1 << 22


def _dft_length(f: np.ndarray, fs: float) -> int | None:
    """The length ``n`` of the DFT grid ``k fs / n`` that every line of ``f`` (Hz) lies on
    (to 1e-8 of a line), or None: lines off any grid up to :data:`_MAX_DFT`."""
    if f.size == 0 or not np.all(np.isfinite(f)):
        return None
    levels = np.unique(np.abs(f))
    candidates = np.concatenate([np.diff(levels), levels[levels > 0]])
    if candidates.size == 0:  # only DC
        return 1
    step = candidates.min()
    n = int(round(fs / step)) if fs / step <= _MAX_DFT else 0
    if n < 1:
        return None
    bins = f * n / fs
    return n if np.abs(bins - np.rint(bins)).max() <= 1e-8 else None


def _frf_direct(taps: np.ndarray, cycles: np.ndarray) -> np.ndarray:
    """``Σ_q taps[..., q] e^{-j 2π c q}`` for each ``c`` of ``cycles`` (cycles per sample),
    in blocks of lines that bound the exponentials' memory: ``(F, n_outputs, n_inputs)``."""
    q = taps.shape[-1]
    rows = max(1, _DIRECT_BLOCK // max(q, 1))
    out = np.empty((cycles.size, *taps.shape[:2]), complex)
    for start in range(0, cycles.size, rows):
        c = cycles[start : start + rows]
        z = np.exp(-2j * np.pi * np.outer(c, np.arange(q)))
        out[start : start + rows] = np.einsum("fq,nmq->fnm", z, taps)
    return out


@dataclass
class Frf:
    """A frequency response estimate.

    Attributes
    ----------
    freqs : ndarray, shape (F,)
        Hz.
    H : ndarray, shape (F, n_outputs, n_inputs), complex
    coherence : ndarray, shape (F, n_outputs)
        Multiple coherence of each output with all inputs (eq 2.7; eq 2.6 for one input).
    ordinary : ndarray, shape (F, n_outputs, n_inputs)
        Ordinary coherence of each output with each input.
    """

    freqs: np.ndarray
    H: np.ndarray
    coherence: np.ndarray
    ordinary: np.ndarray

    def coherent(self, threshold: float = 0.75) -> np.ndarray:
        """Mask ``(F,)`` of the frequencies where every output's coherence exceeds ``threshold``.

        Parameters
        ----------
        threshold : float
            Coherence level; the thesis inverts only where it exceeds 0.75.
        """
        return np.asarray((self.coherence > threshold).all(axis=1))


@dataclass
class StateSpace:
    """A discrete-time state-space model ``x[k+1] = A x[k] + B u[k]``, ``y[k] = C x[k] + D u[k]``.

    Attributes
    ----------
    A, B, C, D : ndarray
    fs : float
        Hz.
    singular_values : ndarray, optional
        From ERA: the Hankel singular values, largest first.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    fs: float
    singular_values: np.ndarray | None = field(default=None, repr=False)

    @property
    def order(self) -> int:
        return self.A.shape[0]

    @property
    def poles(self) -> np.ndarray:
        return np.linalg.eigvals(self.A)

    def frf(self, freqs: object) -> np.ndarray:
        """``H(f) = C (zI - A)⁻¹ B + D`` at ``z = e^{j 2π f / fs}``.

        Parameters
        ----------
        freqs : array_like, shape (F,)
            Hz.

        Returns
        -------
        ndarray, shape (F, n_outputs, n_inputs), complex
        """
        f = as_float_array(freqs, "freqs", 1)
        z = np.exp(2j * np.pi * f / self.fs)
        eye = np.eye(self.order)
        return np.stack([self.C @ np.linalg.solve(zi * eye - self.A, self.B) + self.D for zi in z])

    def markov(self, length: int) -> np.ndarray:
        """Impulse response (Markov parameters) ``D, CB, CAB, ...``.

        Parameters
        ----------
        length : int
            Number of samples.

        Returns
        -------
        ndarray, shape (n_outputs, n_inputs, length)
        """
        length = positive_int(length, "length")
        out = np.empty((self.C.shape[0], self.B.shape[1], length))
        out[:, :, 0] = self.D
        x = self.B
        for k in range(1, length):
            out[:, :, k] = self.C @ x
            x = self.A @ x
        return out

    def to_plant(self) -> Plant:
        """The model as a simulated :class:`~dfid.plants.Plant`."""
        return Plant.discrete(self.A, self.B, self.C, self.D, fs=self.fs)


@dataclass
class TransferFunction:
    """``G(z) = B(z⁻¹) / A(z⁻¹)`` with ``a[0] = 1``, SISO.

    Attributes
    ----------
    b, a : ndarray
        Coefficients of ascending powers of z⁻¹.
    fs : float
        Hz.
    """

    b: np.ndarray
    a: np.ndarray
    fs: float

    @property
    def zeros(self) -> np.ndarray:
        return np.roots(self.b) if self.b.size > 1 else np.array([])

    @property
    def poles(self) -> np.ndarray:
        return np.roots(self.a) if self.a.size > 1 else np.array([])

    def frf(self, freqs: object) -> np.ndarray:
        """``G(e^{j 2π f / fs})``.

        Parameters
        ----------
        freqs : array_like, shape (F,)
            Hz.

        Returns
        -------
        ndarray, shape (F,), complex
        """
        f = as_float_array(freqs, "freqs", 1)
        return scipy.signal.freqz(self.b, self.a, worN=f, fs=self.fs)[1]

    def impulse(self, length: int) -> np.ndarray:
        """The first ``length`` samples of the impulse response, shape ``(length,)``.

        Parameters
        ----------
        length : int
        """
        x = np.zeros(positive_int(length, "length"))
        x[0] = 1.0
        return scipy.signal.lfilter(self.b, self.a, x)
