"""The ILC convergence analysis of thesis 2.4.2 (eqs 2.43-2.49): how much a frequency-domain
ILC step shrinks the error on each line, predicted from the plant, the model and the step.

With the plant ``G = (I + ΔG) Ĝ`` (multiplicative output uncertainty, eq 2.43) and the
update ``U ← U + μ Ĝ⁺ E`` (:class:`dfid.FreqILC`), the error obeys ``E_i = T E_{i-1}`` with
``T = I - μ G Ĝ⁺`` (eq 2.44 when ``Ĝ Ĝ⁺ = I``). The iteration converges on a line when
``‖T‖ < 1`` (eq 2.47); for one channel this is ``|(1/μ - 1) - ΔG| < 1/μ`` (eq 2.49):
``ΔG`` inside the circle of centre ``1/μ - 1`` and radius ``1/μ``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._arrays import as_signal, positive_float, unit_interval
from .exceptions import ShapeError
from .inverse import response_on_lines
from .models import FirModel, Frf

__all__ = ["Contraction", "ilc_contraction"]


@dataclass(frozen=True)
class Contraction:
    """The per-line contraction of a frequency-domain ILC.

    Attributes
    ----------
    freqs : ndarray, shape (F,)
        Hz.
    transfer : ndarray, shape (F, n_outputs, n_outputs), complex
        ``T = I - μ G Ĝ⁺``: one run's map from error spectrum to error spectrum.
    uncertainty : ndarray, shape (F, n_outputs, n_outputs), complex
        ``ΔG = G Ĝ⁺ - I`` (eq 2.43).
    gain : float
        μ.
    """

    freqs: np.ndarray
    transfer: np.ndarray
    uncertainty: np.ndarray
    gain: float

    @property
    def factor(self) -> np.ndarray:
        """``‖T‖₂`` per line, ``(F,)``: the worst direction's shrink per run (eq 2.47)."""
        return np.linalg.norm(self.transfer, ord=2, axis=(1, 2))

    @property
    def converges(self) -> np.ndarray:
        """Lines where every error direction shrinks, ``(F,)`` bool."""
        return self.factor < 1.0

    def in_circle(self) -> np.ndarray:
        """Eq 2.49 for one output: ``|(1/μ - 1) - ΔG| < 1/μ`` per line, ``(F,)`` bool.

        Raises
        ------
        ShapeError
            More than one output (2.49 is the SISO case).
        """
        if self.uncertainty.shape[1] != 1:
            raise ShapeError("eq 2.49 is the single-output case; use converges")
        mu = self.gain
        return np.abs((1 / mu - 1) - self.uncertainty[:, 0, 0]) < 1 / mu

    def predict_nee_db(self, error: object, runs: int) -> np.ndarray:
        """The NEE (dB) each of ``runs`` ILC runs would leave, per output, starting from the
        error ``error`` (the first run's, e.g. the target itself for a zero first drive),
        with the record's DFT lines matching :attr:`freqs`.

        Parameters
        ----------
        error : array_like, shape (samples, n_outputs)
        runs : int

        Returns
        -------
        ndarray, shape (runs + 1, n_outputs)
            Row 0 is 0 dB (the starting error).
        """
        e = as_signal(error, "error", self.transfer.shape[1])
        spectrum = np.fft.rfft(e, axis=0)
        if spectrum.shape[0] != self.freqs.size:
            raise ShapeError(
                f"the error has {spectrum.shape[0]} DFT lines, the analysis {self.freqs.size}"
            )
        # One-sided spectrum: the lines between DC and Nyquist count twice.
        weights = np.full(spectrum.shape[0], 2.0)
        weights[0] = 1.0
        if e.shape[0] % 2 == 0:
            weights[-1] = 1.0
        start = np.einsum("f,fn->n", weights, np.abs(spectrum) ** 2)
        out = [np.zeros(e.shape[1])]
        current = spectrum
        for _ in range(runs):
            current = np.einsum("fnk,fk->fn", self.transfer, current)
            energy = np.einsum("f,fn->n", weights, np.abs(current) ** 2)
            with np.errstate(divide="ignore"):
                out.append(10 * np.log10(energy / start))
        return np.array(out)


def ilc_contraction(
    plant: Frf | FirModel,
    model: Frf | FirModel,
    freqs: object,
    *,
    gain: float = 1.0,
    inverse: np.ndarray | None = None,
) -> Contraction:
    """Predict the per-line contraction of ``U ← U + μ Ĝ⁺ E`` (thesis eqs 2.43-2.49).

    Parameters
    ----------
    plant : Frf or FirModel
        The true (or best known) plant ``G``: on a simulated rig, its impulse response.
    model : Frf or FirModel
        The model ``Ĝ`` the ILC inverts.
    freqs : array_like, shape (F,)
        Hz: for a record of K samples, ``np.fft.rfftfreq(K, 1 / fs)``.
    gain : float
        μ in (0, 1].
    inverse : ndarray, shape (F, n_inputs, n_outputs), optional
        The ILC's ``Ĝ⁺`` on those lines (e.g. ``FreqILC.pinv``, regularized); default the
        plain pseudo-inverse of the model.

    Returns
    -------
    Contraction
    """
    f = np.asarray(freqs, dtype=float)
    mu = unit_interval(positive_float(gain, "gain"), "gain")
    G, _ = response_on_lines(plant, f, coherence_min=0.0)
    Ghat, _ = response_on_lines(model, f, coherence_min=0.0)
    if G.shape[1:] != Ghat.shape[1:]:
        raise ShapeError(f"the plant is {G.shape[1:]} but the model is {Ghat.shape[1:]}")
    pinv = np.linalg.pinv(Ghat) if inverse is None else np.asarray(inverse, dtype=complex)
    if pinv.shape != (f.size, G.shape[2], G.shape[1]):
        raise ShapeError(
            f"inverse must be (lines, inputs, outputs) = {(f.size, G.shape[2], G.shape[1])}, "
            f"got {pinv.shape}"
        )
    loop = np.einsum("fnm,fmk->fnk", G, pinv)
    eye = np.eye(G.shape[1])[None]
    return Contraction(f, eye - mu * loop, loop - eye, mu)
