"""Path-by-path identification of a room (thesis D.1): one speaker at a time, every
microphone recorded."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .. import ident
from .._arrays import as_signal, positive_float, positive_int
from ..alignment import align, resample
from ..exceptions import ParameterError
from ..gate import DEFAULT_GATE, MeasurementGate
from ..limits import DriveLimits
from ..models import FirModel, Frf
from ..rig import Rig, checked_rig
from ..signals import chirp, taper
from .targets import BAND

__all__ = ["MAX_DRIFT", "STRETCH", "PathIdentification", "identify_paths"]


@dataclass
class PathIdentification:
    """What :func:`identify_paths` measured and fitted.

    Attributes
    ----------
    model : FirModel
        Taps ``(n_outputs, n_inputs, taps)``, output units per input unit.
    frf : Frf
        Per speaker, the H1 estimate from its own chirps; ``H`` and the coherences stacked
        to ``(F, n_outputs, n_inputs)``.
    drive, response : ndarray
        The acquisition: ``(samples, n_inputs)`` played, ``(samples, n_outputs)`` recorded.
    blocks : list of slice
        Where each speaker's chirps sit in the acquisition.
    nee_db : ndarray, shape (n_outputs, n_inputs)
        The fitted path's NEE over its own block (dB).
    drift : float
        The recording clock's rate error found and removed before the fit (where it
        stretches the acquisition by more than :data:`STRETCH` samples): sample ``m`` of
        ``response`` was taken at ``m (1 + drift)`` samples of the drive's clock (0 with
        one chirp per speaker, which cannot tell it).
    """

    model: FirModel
    frf: Frf
    drive: np.ndarray
    response: np.ndarray
    blocks: list[slice]
    nee_db: np.ndarray = field(repr=False)
    drift: float = 0.0


#: The largest clock rate error :func:`identify_paths` looks for (1000 ppm).
MAX_DRIFT = 1e-3
#: The stretch of the acquisition (samples) below which the drift found is left in it:
#: resampling costs more accuracy than that removes.
STRETCH = 1e-2


def identify_paths(
    rig: Rig,
    *,
    taps: int = 512,
    seconds: float = 40.0,
    repeats: int = 2,
    f0: float = BAND[0],
    f1: float = BAND[1],
    amplitude: float | None = None,
    gap: float = 0.5,
    method: str = "lstsq",
    passes: int = 20,
    safety: float = 0.005,
    ridge: float = 1e-6,
    nperseg: int = 2048,
    gate: MeasurementGate | None = DEFAULT_GATE,
) -> PathIdentification:
    """Identify every speaker-to-microphone path, one speaker at a time (thesis D.1).

    Each speaker in turn plays ``repeats`` linear chirps from ``f0`` to ``f1`` while the
    others are silent and every microphone records. The chirps go out in one acquisition,
    each followed by ``gap`` seconds of silence: a batch DAQ starts every acquisition after
    its own unknown latency, and paths identified in separate acquisitions would disagree
    by it, which ruins a MIMO model. One acquisition gives every path the same latency, and
    the replication is blind to a delay common to all paths.

    A DAQ whose recording clock runs off the generator's stretches the acquisition: over a
    chirp each frequency arrives a little later than the last, and over two speakers' chirps
    one path's phase slides against the other's (4 ppm over 80 s at 12 kHz is 4 samples,
    120° at 2 kHz), which a MIMO inverse cannot survive. The same chirp played twice by one
    speaker comes back shifted by the drift times the time between them: that shift is
    found (the first chirp's fit predicting the last, aligned to it to a fraction of a
    sample), the whole response is resampled onto the drive's clock, and the paths are
    fitted to that.

    Parameters
    ----------
    rig : Rig
    taps : int
        FIR length per path (512 at 12 kHz is 43 ms: the woofer's ring and the propagation).
    seconds : float
        Sweep time per speaker, split into ``repeats`` chirps (the thesis: one of 40 s).
    repeats : int
        Chirps per speaker; two or more also find the recording clock's drift.
    f0, f1 : float
        Sweep band (Hz).
    amplitude : float, optional
        Chirp amplitude in drive units. Default 1 (V), or less where the rig's limits ask
        for it (90 % of the largest chirp they admit: a sound card's ±0.9 full scale gives
        0.81); an amplitude given over the limits is refused.
    gap : float
        Silence after each chirp (s), longer than the room's ring plus the DAQ latency.
    method : {"lstsq", "lms"}
        Exact least squares, or LMS (eq 2.25).
    passes : int
        LMS passes over each block.
    safety : float
        LMS step as a fraction of the eq 2.28 bound (:func:`dfid.ident.lms`). A chirp excites
        one frequency at a time, and a large step tracks the sweep instead of averaging over
        it: the frozen model then fits only the last frequencies (0.5 with 2 passes gives
        -0.4 dB NEE on the room's 10 s identification, 0.005 with 20 passes -44 dB, as least
        squares).
    ridge : float
        Least-squares regularisation relative to the drive's energy: a chirp leaves the band
        above ``f1`` unexcited, which makes the exact normal equations singular.
    nperseg : int
        Welch segment length of the H1 check.
    gate : MeasurementGate, optional
        The checks the recording passes (:class:`dfid.MeasurementGate`; None: none).

    Returns
    -------
    PathIdentification
    """
    if method not in ("lstsq", "lms"):
        raise ParameterError(f"method must be 'lstsq' or 'lms', got {method!r}")
    rig = checked_rig(rig)
    taps = positive_int(taps, "taps")
    repeats = positive_int(repeats, "repeats")
    fs = float(rig.fs)
    limits: DriveLimits | None = getattr(rig, "limits", None)
    if amplitude is None:
        amplitude = 1.0
        if limits is not None:
            amplitude = min(amplitude, float(limits.sine_amplitude(rig.n_inputs, f1).min()))
        if not amplitude > 0:
            raise ParameterError("the rig's limits leave no room for an identification chirp")
    sweep = chirp(positive_float(seconds, "seconds") / repeats, fs, f0, f1, amplitude=amplitude)
    sweep = taper(sweep[:, 0], fs, 0.05)[:, 0]
    silence = int(round(positive_float(gap, "gap") * fs))
    if silence < taps:
        raise ParameterError(f"gap must be at least the model length ({taps / fs:.3f} s)")
    drive, blocks = _chirps(sweep, silence, repeats, rig.n_inputs)
    if limits is not None:
        limits.check(drive, fs)
    if gate is None:
        response = as_signal(rig.run(drive), "response", rig.n_outputs)
    else:
        response, _ = gate.acquire(rig, drive, what="the path identification")
    period = sweep.size + silence
    drift = _drift(drive, response, blocks, period, repeats, taps, fs, ridge)
    steady = response
    if abs(drift) * response.shape[0] > STRETCH:
        steady = resample(response, np.arange(response.shape[0]) / (1.0 + drift))
    h = np.zeros((rig.n_outputs, rig.n_inputs, taps))
    fit_nee = np.zeros((rig.n_outputs, rig.n_inputs))
    frfs = []
    for i, b in enumerate(blocks):
        u, y = drive[b, i : i + 1], steady[b]
        if method == "lstsq":
            path = ident.lstsq(u, y, taps, fs=fs, ridge=ridge)
        else:
            path = ident.lms(u, y, taps, fs=fs, passes=passes, safety=safety, score_passes=False)
        h[:, i, :] = path.taps[:, 0, :]
        with np.errstate(divide="ignore"):  # a microphone the speaker never reaches: -inf
            fit_nee[:, i] = 10 * np.log10(path.nee(u, y))
        frfs.append(ident.h1(u, y, fs, nperseg=nperseg))
    frf = Frf(
        freqs=frfs[0].freqs,
        H=np.concatenate([f.H for f in frfs], axis=2),
        coherence=np.stack([f.coherence for f in frfs], axis=2).min(axis=2),
        ordinary=np.concatenate([f.ordinary for f in frfs], axis=2),
    )
    return PathIdentification(
        model=FirModel(h, fs),
        frf=frf,
        drive=drive,
        response=response,
        blocks=blocks,
        nee_db=fit_nee,
        drift=drift,
    )


def _chirps(
    sweep: np.ndarray, silence: int, repeats: int, speakers: int
) -> tuple[np.ndarray, list[slice]]:
    """The acquisition's drive: each speaker in turn plays ``sweep`` ``repeats`` times, each
    followed by ``silence`` samples; and each speaker's slice of it."""
    period = sweep.size + silence
    block = repeats * period
    drive = np.zeros((speakers * block, speakers))
    blocks = []
    for i in range(speakers):
        for r in range(repeats):
            start = i * block + r * period
            drive[start : start + sweep.size, i] = sweep
        blocks.append(slice(i * block, (i + 1) * block))
    return drive, blocks


def _drift(
    drive: np.ndarray,
    response: np.ndarray,
    blocks: list[slice],
    period: int,
    repeats: int,
    taps: int,
    fs: float,
    ridge: float,
) -> float:
    """The recording clock's rate error: for each speaker, its first chirp's fit predicts
    its last, and the shift of the last behind that prediction over the samples between
    them; the mean over the speakers any microphone hears (0 with one chirp each)."""
    if repeats < 2:
        return 0.0
    apart = (repeats - 1) * period
    found = []
    for i, b in enumerate(blocks):
        first = slice(b.start, b.start + period)
        last = slice(b.start + apart, b.start + apart + period)
        u, y = drive[:, i : i + 1], response
        if not np.any(y[first]) or not np.any(y[last]):
            continue
        fit = ident.lstsq(u[first], y[first], taps, fs=fs, ridge=ridge)
        predicted = fit.simulate(u[last])
        if not np.any(predicted):
            continue
        shift = align(y[last], predicted, fs=fs, max_lag=max(MAX_DRIFT * apart, 2.0) / fs)
        found.append(-shift.lag / apart)
    return float(np.mean(found)) if found else 0.0
