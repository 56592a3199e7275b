"""What an identification says about itself: a model that fits noise where the drive had no
energy, a target the identification did not cover, the rig's noise floor."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .._arrays import (
    as_signal,
    positive_float,
    positive_int,
    warn_user,
)
from ..models import FirModel


class NoiseFitWarning(UserWarning):
    """An identified model's gain is largest where the drive did not excite the rig: it fits
    measurement noise there, or the tail of a response longer than its taps."""


def noise_fit(
    model: FirModel, drive: np.ndarray, floor_db: float = -60.0
) -> tuple[float, float] | None:
    """Whether ``model`` fits noise: its largest gain (largest singular value per line)
    lies where ``drive``'s PSD is below ``floor_db`` of its peak, and exceeds its largest
    gain where the drive had energy by more than 10 dB.

    Measured on the mild cubic bench with its white-pink drive and a 1000-tap least-squares
    fit: the out-of-band peak over the in-band peak is 0 dB without noise and at 60 dB SNR,
    12 dB at 40 dB SNR and 14 dB at 30 dB.

    Parameters
    ----------
    model : FirModel
    drive : ndarray, shape (samples, n_inputs)
        The identification drive.
    floor_db : float

    Returns
    -------
    (float, float) or None
        The excess in dB and the frequency (Hz) of the out-of-band peak, or None.
    """
    found = dead_band_excess(model, drive, floor_db)
    return found if found is not None and found[0] > 10 else None


def dead_band_excess(
    model: FirModel, drive: np.ndarray, floor_db: float = -60.0
) -> tuple[float, float] | None:
    """How far (dB) ``model``'s largest gain where ``drive``'s PSD is below ``floor_db`` of
    its peak lies above its largest gain where it is not, and at what frequency (Hz); None
    when the drive covers every line or none.

    Parameters
    ----------
    model : FirModel
    drive : ndarray, shape (samples, n_inputs)
    floor_db : float
    """
    from ..metrics import welch
    from ..operator import symbol

    size = max(4096, 1 << int(np.ceil(np.log2(4 * model.n_taps))))
    g = symbol(model.taps, size)
    gain = np.linalg.svd(g, compute_uv=False)[:, 0] ** 2  # the largest per line
    freqs = np.arange(gain.size) * model.fs / size
    f, p = welch(drive, model.fs, min(4096, drive.shape[0]))
    level = np.interp(freqs, f, p.max(axis=1))
    dead = level < 10 ** (floor_db / 10) * level.max()
    if not dead.any() or dead.all():
        return None
    excess = 10 * np.log10(max(gain[dead].max(), 1e-300) / max(gain[~dead].max(), 1e-300))
    return float(excess), float(freqs[dead][np.argmax(gain[dead])])


class UncoveredTargetWarning(UserWarning):
    """A target has energy where the identification drive had none: there the model is a
    guess, and a drive iterated on it converges slowly or not at all."""


def uncovered(
    drive: object, target: object, fs: float, *, floor_db: float = -40.0
) -> tuple[float, tuple[float, float] | None]:
    """How much of the target's energy lies where the identification drive had none.

    Both are Welch-averaged on the same lines (2 s segments, rounded up to a power of two, at
    most a quarter of the shorter record: half-hertz lines, fine enough that a road's
    1-5 Hz body modes are not smeared into a drive that starts at 5 Hz); a line is
    unexcited where the drive's power, summed over its inputs, is ``floor_db`` or more
    below its largest line.

    Parameters
    ----------
    drive : array_like, shape (samples, n_inputs)
        The identification drive.
    target : array_like, shape (samples, n_outputs)
    fs : float
        Hz.
    floor_db : float
        dB below the drive's peak line.

    Returns
    -------
    fraction : float
        Of the target's energy (summed over outputs) on unexcited lines, 0 to 1.
    band : (float, float) or None
        The unexcited lines between which 98 % of that energy lies (its 1st and 99th
        percentiles in frequency, Hz).
    """
    from ..metrics import welch

    fs = positive_float(fs, "fs")
    u = as_signal(drive, "drive")
    d = as_signal(target, "target")
    seg = max(8, min(1 << int(np.ceil(np.log2(2 * fs))), min(u.shape[0], d.shape[0]) // 4))
    freqs, puu = welch(u - u.mean(axis=0), fs, seg)
    _, pdd = welch(d - d.mean(axis=0), fs, seg)
    excitation = puu.sum(axis=1)
    energy = pdd.sum(axis=1)
    total = energy.sum()
    if total <= 0 or excitation.max() <= 0:
        return 0.0, None
    dead = excitation < excitation.max() * 10 ** (floor_db / 10)
    unexcited = np.where(dead, energy, 0.0)
    fraction = float(unexcited.sum() / total)
    if fraction <= 0:
        return fraction, None
    share = np.cumsum(unexcited) / unexcited.sum()
    lo, hi = np.searchsorted(share, [0.01, 0.99])
    return fraction, (float(freqs[lo]), float(freqs[min(hi, len(freqs) - 1)]))


class WeakDriveWarning(UserWarning):
    """An identification response stands too little above the rig's noise floor."""


class SilentFloorWarning(UserWarning):
    """A rig measured exactly the same value on an output all through its rest record."""


@dataclass(frozen=True)
class NoiseFloor:
    """What a rig measures with its drive at zero: the floor an identification must clear.

    Attributes
    ----------
    fs : float
        Hz.
    rms : ndarray, shape (n_outputs,)
        Each output's noise RMS, in its unit.
    freqs : ndarray, shape (F,)
        Hz.
    psd : ndarray, shape (F, n_outputs)
        Welch PSD of the noise (unit² / Hz).
    """

    fs: float
    rms: np.ndarray
    freqs: np.ndarray
    psd: np.ndarray

    def snr_db(self, response: object) -> np.ndarray:
        """``20 log10(RMS response / RMS noise)`` per output (dB); inf on a noiseless
        output.

        Parameters
        ----------
        response : array_like, shape (samples, n_outputs)
        """
        y = as_signal(response, "response", self.rms.size)
        level = np.sqrt(np.mean((y - y.mean(axis=0)) ** 2, axis=0))
        with np.errstate(divide="ignore"):
            return 20 * np.log10(level / self.rms)

    def check(
        self, response: object, *, min_snr_db: float = 30.0, names: Sequence[str] | None = None
    ) -> np.ndarray:
        """:meth:`snr_db`, warning (:class:`WeakDriveWarning`) for each output below
        ``min_snr_db``: there the identification fits noise, and a model's inverse
        amplifies it.

        Parameters
        ----------
        response : array_like, shape (samples, n_outputs)
            The identification drive's measured response.
        min_snr_db : float
            30 dB: a model error of about 3 %.
        names : sequence of str, optional

        Returns
        -------
        ndarray, shape (n_outputs,)
        """
        snr = self.snr_db(response)
        weak = [int(i) for i in np.flatnonzero(snr < min_snr_db)]
        if weak:
            label = [names[i] if names else f"output {i}" for i in weak]
            listed = ", ".join(f"{n} ({snr[i]:.1f} dB)" for n, i in zip(label, weak, strict=True))
            warn_user(
                f"the identification drive stands less than {min_snr_db:g} dB above the "
                f"noise floor on {listed}: raise its level (within the limits) or "
                "lengthen it, or the model fits noise there",
                WeakDriveWarning,
            )
        return snr


def noise_floor(rig, seconds: float = 10.0, *, nperseg: int | None = None) -> NoiseFloor:
    """Measure ``rig`` with a zero drive for ``seconds``: its noise floor per output.

    Parameters
    ----------
    rig : Rig
    seconds : float
    nperseg : int, optional
        Welch segment (default ``fs / 10`` rounded to a power of two).

    Returns
    -------
    NoiseFloor

    Warns
    -----
    SilentFloorWarning
        An output held exactly one value: no converter measures that (it has noise of its
        own, a least bit at least), so the channel is not measuring, or the rig is a
        simulation whose noise scales with its response (``snr_db``: none at rest; give
        ``noise_rms`` for a floor). Against a floor of zero every identification passes
        :meth:`NoiseFloor.check`.
    """
    from ..metrics import default_nperseg, welch

    fs = positive_float(rig.fs, "fs")
    k = int(round(positive_float(seconds, "seconds") * fs))
    y = as_signal(rig.run(np.zeros((k, rig.n_inputs))), "response", rig.n_outputs)
    silent = [int(i) for i in np.flatnonzero(np.ptp(y, axis=0) == 0)]
    if silent:
        names = getattr(rig, "output_names", None)
        label = ", ".join(str(names[i]) if names else f"output {i}" for i in silent)
        warn_user(
            f"at rest for {seconds:g} s the rig measured one value, exactly, on {label}: a "
            "converter always carries some noise, so the channel is not measuring (or the rig "
            "is a simulation whose noise scales with its response, as snr_db's does); the "
            "noise floor there is zero, and no drive is too weak against it",
            SilentFloorWarning,
        )
    y = y - y.mean(axis=0)  # the offset is the rig at rest, not noise
    seg = min(default_nperseg(fs) if nperseg is None else positive_int(nperseg, "nperseg"), k)
    freqs, psd = welch(y, fs, seg)
    return NoiseFloor(fs, np.sqrt(np.mean(y**2, axis=0)), freqs, psd)
