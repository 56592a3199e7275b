"""The two loop architectures of thesis 7.2.3: the model in the loop, and the measurement
aligned to the model's prediction in the loop."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._arrays import as_signal, positive_float, positive_int
from ..alignment import align
from ..metrics import nee_db, spectral_nee_db
from ..models import FirModel
from ..replicate import ReplicationResult, replicate
from ..rig import ModelRig, Rig, StandIn
from .targets import BAND

__all__ = ["AlignedRig", "LoopResult", "measured_in_the_loop", "model_in_the_loop"]


@dataclass
class LoopResult:
    """A replication on an acoustic rig, scored as the thesis scored it.

    Attributes
    ----------
    replication : ReplicationResult
        What the loop did (against the model for model-in-the-loop).
    drives : ndarray, shape (runs, samples, n_inputs)
        The drive of every accepted run, in order.
    measured : ndarray, shape (runs, samples, n_outputs)
        What the rig recorded for each of them.
    spectral_nee_db : ndarray, shape (runs, n_outputs)
        Spectral NEE of each measurement against the target over ``band``.
    model_spectral_nee_db : ndarray, shape (runs, n_outputs)
        The same for the model's output.
    nee_db : ndarray, shape (runs, n_outputs)
        Time-domain NEE of each measurement, after aligning it to the target, over the
        samples the aligned measurement recorded (:attr:`dfid.alignment.Alignment.recorded`).
    band : (float, float)
    """

    replication: ReplicationResult
    drives: np.ndarray
    measured: np.ndarray
    spectral_nee_db: np.ndarray
    model_spectral_nee_db: np.ndarray
    nee_db: np.ndarray
    band: tuple[float, float]

    @property
    def reduction_db(self) -> np.ndarray:
        """Spectral NEE reduction (dB, positive is better) from the first run to the last
        measured one, per output: the quantity of Table 7.2."""
        return self.spectral_nee_db[0] - self.spectral_nee_db[-1]


def _scored(
    replication: ReplicationResult,
    drives: list[np.ndarray],
    measured: list[np.ndarray],
    model: FirModel,
    target: np.ndarray,
    fs: float,
    band: tuple[float, float],
) -> LoopResult:
    spec, model_spec, time_nee = [], [], []
    for u, y in zip(drives, measured, strict=True):
        spec.append(spectral_nee_db(y, target, fs, band=band))
        model_spec.append(spectral_nee_db(model.simulate(u), target, fs, band=band))
        d = target
        if np.any(y):  # scored where the aligned record was measured, not on its fill
            a = align(y, target, fs=fs)
            y, d = a.aligned[a.recorded], target[a.recorded]
        time_nee.append(nee_db(d - y, d))
    return LoopResult(
        replication=replication,
        drives=np.array(drives),
        measured=np.array(measured),
        spectral_nee_db=np.array(spec),
        model_spectral_nee_db=np.array(model_spec),
        nee_db=np.array(time_nee),
        band=band,
    )


def model_in_the_loop(
    rig: Rig,
    model: FirModel,
    target: object,
    method,
    iterations: int = 20,
    *,
    band: tuple[float, float] = BAND,
    validate_every: int = 1,
    **replicate_options,
) -> LoopResult:
    """Iterate against the model; play the drives on the rig only to validate them (7.2.3).

    The method never sees a measurement, so the DAQ's latency and clock drift cannot corrupt
    the update; the measurements tell how well the drive works on the real rig. The rig's
    limits bound every drive the model loop proposes.

    Parameters
    ----------
    rig : Rig
    model : FirModel
        Identified on ``rig`` (:func:`identify_paths`).
    target : array_like, shape (samples, n_outputs)
    method : Method
        e.g. :class:`dfid.PTFxLMS` over the same model.
    iterations : int
        Model runs, the zero drive included.
    band : (float, float)
        Where spectral NEE is summed (Hz).
    validate_every : int
        Play every n-th accepted drive on the rig (and the last one always).
    **replicate_options
        Passed to :func:`dfid.replicate` (``tol_db``, ``relax``, ``progress``...).

    Returns
    -------
    LoopResult
    """
    d = as_signal(target, "target", rig.n_outputs)
    every = positive_int(validate_every, "validate_every")
    proxy = ModelRig(model, limits=getattr(rig, "limits", None))
    accepted: list[np.ndarray] = []

    def keep(run: int, info: dict) -> None:
        if info["accepted"]:
            accepted.append(info["drive"])

    rep = replicate(proxy, d, method, iterations, callback=keep, **replicate_options)
    chosen = accepted[::every]
    if chosen[-1] is not accepted[-1]:
        chosen.append(accepted[-1])
    measured = [as_signal(rig.run(u), "response", rig.n_outputs) for u in chosen]
    return _scored(rep, chosen, measured, model, d, float(rig.fs), band)


class AlignedRig(StandIn):
    """A rig whose every measurement is aligned to the model's prediction of its drive.

    Used by :func:`measured_in_the_loop`; the delay of each acquisition is in ``lags``. The
    samples an acquisition did not record (the last ``lag`` of a late one, once advanced)
    are the model's prediction, not zeros: the error a method sees there is the one the
    model predicts, not the whole target.

    Parameters
    ----------
    rig : Rig
    model : FirModel
    max_lag : float
        Largest delay to look for (s).
    drift : bool
        Also estimate and remove a sample-clock drift (see :func:`dfid.align`).
    """

    def __init__(
        self, rig: Rig, model: FirModel, *, max_lag: float = 0.05, drift: bool = True
    ) -> None:
        self.rig = rig
        self.model = model
        self.max_lag = positive_float(max_lag, "max_lag")
        self.drift = bool(drift)
        super().__init__(rig)
        self.aligned = True  # what it returns is aligned to the model
        self.lags: list[float] = []
        self.drifts: list[float] = []

    def run(self, drive: object) -> np.ndarray:
        """Play ``drive`` on the rig; return the measurement aligned to ``model(drive)``.

        Parameters
        ----------
        drive : array_like, shape (samples, n_inputs)
        """
        u = as_signal(drive, "drive", self.n_inputs)
        y = as_signal(self.rig.run(u), "response", self.n_outputs)
        predicted = self.model.simulate(u)
        if not np.any(predicted) or not np.any(y):
            self.lags.append(0.0)
            self.drifts.append(0.0)
            return y
        a = align(y, predicted, fs=self.fs, max_lag=self.max_lag, drift=self.drift)
        self.lags.append(a.lag)
        self.drifts.append(a.drift)
        unrecorded = ~a.recorded
        out = a.aligned
        out[unrecorded] = predicted[unrecorded]
        return out


def measured_in_the_loop(
    rig: Rig,
    model: FirModel,
    target: object,
    method,
    iterations: int = 20,
    *,
    band: tuple[float, float] = BAND,
    max_lag: float = 0.05,
    drift: bool = True,
    **replicate_options,
) -> LoopResult:
    """Drive the update by the aligned measurement (7.2.3, the sine experiments).

    Each acquisition is aligned to the model's prediction of the drive played (not to the
    target, which the first drives are far from), so the error the method sees is free of
    the DAQ's start latency and, with ``drift``, of its clock's rate error: the thesis's DAQ
    could not be aligned this way for speech, which is why it kept the model in the loop.

    Parameters
    ----------
    rig : Rig
    model : FirModel
    target : array_like, shape (samples, n_outputs)
        As recorded; its own acquisition delay only shifts the drive found.
    method : Method
    iterations : int
        Rig runs, the first included.
    band : (float, float)
        Where spectral NEE is summed (Hz).
    max_lag : float
        Largest acquisition delay to look for (s).
    drift : bool
        Estimate and remove the clock drift of each acquisition too.
    **replicate_options
        Passed to :func:`dfid.replicate`.

    Returns
    -------
    LoopResult
    """
    d = as_signal(target, "target", rig.n_outputs)
    aligned = AlignedRig(rig, model, max_lag=max_lag, drift=drift)
    drives: list[np.ndarray] = []
    measured: list[np.ndarray] = []

    def keep(run: int, info: dict) -> None:
        if info["accepted"]:
            drives.append(info["drive"])
            measured.append(info["response"])

    rep = replicate(aligned, d, method, iterations, callback=keep, **replicate_options)
    return _scored(rep, drives, measured, model, d, float(rig.fs), band)
