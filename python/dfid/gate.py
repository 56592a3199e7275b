"""The measurement gate: the checks every acquisition passes before a method, an
identification or a session sees it, and the re-acquisition of one that fails them.

A broken measurement (a sound card returning silence, a transducer cable that drops out, a
converter stuck at full scale, a DAQ whose latency jumped, a channel wired through the wrong
gain) looks like data. Replicating against it teaches a method garbage and plays the
garbage's drive on the rig. Each check is cheap next to a rig run, and each is documented
with what it catches in the user's guide (section "Measurements you can trust").
"""

from __future__ import annotations

import numbers
from dataclasses import dataclass
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from ._arrays import as_signal
from .exceptions import DaqError, ParameterError
from .latency import SHIFT_SHARE, shift_of

if TYPE_CHECKING:
    from .models import FirModel
    from .rig import Rig

__all__ = [
    "DEFAULT_GATE",
    "Finding",
    "Local",
    "MeasurementGate",
    "gains_of",
]

#: A stretch is expected to move when the prediction's steps average at least this fraction
#: of their average over the record there.
QUIET = 0.01

#: A flat end of the record shorter than this (s) is a latency that grew, not a dropout
#: (the alignment's and the shift's window).
LATE = 0.1

#: Without a model, when the drive's do: a response lags its drive, so the silence after a
#: drive's pause (a loopback's exact zeros) runs on into its next burst by the latency.
DRIVE_QUIET = 0.5

#: How many times its relative miss of the last measurement a model may miss the response to
#: a change of drive on a channel (and at least 100 %): the gain check's band widens by it.
#: A channel a model predicts within -10 dB keeps the band a change alone gives; one the
#: model cannot predict (a short identification, a channel where the rig is nonlinear) is
#: not judged on that prediction.
MISS_FACTOR = 3.0


class Local(NamedTuple):
    """:meth:`MeasurementGate.predict`'s prediction from the last measurement.

    Attributes
    ----------
    expected : ndarray, shape (samples, n_outputs)
        The last response plus the model's response to the change of drive.
    change : ndarray, shape (samples, n_outputs)
        The model's response to the change of drive.
    miss : ndarray, shape (n_outputs,)
        Per channel, the RMS of the model's error on the last measurement over that
        measurement's RMS (0: it predicted it exactly).
    """

    expected: np.ndarray
    change: np.ndarray
    miss: np.ndarray


@dataclass(frozen=True)
class Finding:
    """One way a measurement failed the gate.

    Attributes
    ----------
    channel : int or None
        The output channel (None: the record as a whole).
    check : {"non-finite", "dead", "dropout", "full-scale", "latency", "gain"}
    detail : str
    """

    channel: int | None
    check: str
    detail: str

    def __str__(self) -> str:
        where = "" if self.channel is None else f"channel {self.channel}: "
        return f"{where}{self.check}: {self.detail}"


def _rms_ratio(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Per column, the RMS of ``a`` over the RMS of ``b`` (both ``(samples, channels)``)."""
    return np.sqrt(np.einsum("kc,kc->c", a, a) / np.maximum(np.einsum("kc,kc->c", b, b), 1e-300))


def _runs(same: np.ndarray, shortest: int) -> list[tuple[int, int]]:
    """``[start, stop)`` of the runs of True in ``same`` at least ``shortest`` long."""
    edges = np.flatnonzero(np.diff(np.r_[0, same.astype(np.int8), 0]))
    starts, stops = edges[::2], edges[1::2]
    keep = stops - starts >= shortest
    return list(zip(starts[keep].tolist(), stops[keep].tolist(), strict=True))


def _number(value: object, name: str, *, low: float = 0.0, integer: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ParameterError(f"{name} must be a number, got {value!r}")
    if not np.isfinite(float(value)) or float(value) < low:
        raise ParameterError(f"{name} must be finite and at least {low:g}, got {value!r}")
    if integer and float(value) != round(float(value)):
        raise ParameterError(f"{name} must be a whole number, got {value!r}")
    return float(value)


def gains_of(response: np.ndarray, prediction: np.ndarray, tolerance: float) -> np.ndarray:
    """Per channel, the least-squares gain of ``response`` on ``prediction`` (unbiased by
    noise that is independent of the drive), or NaN where it is not known to better than
    ``tolerance`` (a fraction: its standard error, from the residual, above a third of it)
    or the prediction is zero.

    Parameters
    ----------
    response, prediction : ndarray, shape (samples, n_outputs)
    tolerance : float

    Returns
    -------
    ndarray, shape (n_outputs,)
    """
    pp = np.einsum("kc,kc->c", prediction, prediction)
    yp = np.einsum("kc,kc->c", response, prediction)
    out = np.full(pp.shape, np.nan)
    for ch in np.flatnonzero(pp > 0):
        gain = yp[ch] / pp[ch]
        residual = response[:, ch] - gain * prediction[:, ch]
        error = np.sqrt(np.mean(residual**2) / pp[ch])
        if error <= tolerance / 3 * abs(gain):
            out[ch] = gain
    return out


@dataclass(frozen=True)
class MeasurementGate:
    """The checks every acquisition passes before it is used, and how often a failed one is
    acquired again.

    Each check is per output channel. The reference is the response expected of the drive
    when a model is known (the replication loop's, :meth:`predict`: the last measurement
    plus the model's response to the change of drive), else the drive (an
    identification's). The model's own prediction of a nonlinear rig misses its gain by dB
    and its phase by samples, differently at each drive level; the prediction of a change
    from the last run does not, so it tells a fault from the rig.

    - **non-finite**: a NaN or infinity anywhere.
    - **dead**: a channel that never changes (an all-zero record, a disconnected input)
      while the reference moves.
    - **dropout**: at least ``dropout`` seconds of one repeated value (exact zeros from a
      sound card, a held sample from a DAQ) where the reference moves (its steps there
      average at least 1 % of their average over the record, 50 % for a drive, which the
      response lags); a flat start shorter than half the record, or end shorter than 0.1 s,
      is the rig's latency or rest, and a stretch where every input holds its value too (a
      drive held at a limit) is a rig that settled, as is one whose prediction stays within
      the converter's step (a rig's ``resolution``) of the held value. Without a model, a rig
      of several inputs is checked only for dead channels: which input reaches which
      output is not known.
    - **full-scale**: two samples in a row at the converter's full scale (``full_scale``,
      default the rig's ``full_scale`` attribute), a clipped or railed converter.
    - **latency**: the measurement is shifted from the prediction from the last run
      (:func:`shift_of`) by more than ``lag`` seconds (at least one sample): a DAQ's
      latency jumped.
    - **gain**: its least-squares gain on that prediction (:func:`gains_of`) is off by
      more than ``gain_db``, and its gain on the model's own prediction is off the same way
      by more than half of it: a sensor's sensitivity or a DAQ range changed. The band
      widens by the change of drive's share of the prediction, times
      :data:`MISS_FACTOR` times the model's miss of the last measurement on that channel
      when that product is over 1 (a miss over a third: a channel the model cannot
      predict).

    Parameters
    ----------
    retries : int
        Acquisitions made again after one fails, before :class:`~dfid.exceptions.DaqError`.
    dropout : float
        Seconds; the shortest flat stretch that counts (at least 4 samples).
    lag : float
        Seconds.
    gain_db : float
        dB.
    full_scale : float or array_like, optional
        Per output channel or for all, in the response's unit.
    """

    retries: int = 2
    dropout: float = 0.01
    lag: float = 0.004
    gain_db: float = 4.0
    full_scale: object = None

    def __post_init__(self) -> None:
        _number(self.retries, "retries", integer=True)
        for name in ("dropout", "lag", "gain_db"):
            if not _number(getattr(self, name), name) > 0:
                raise ParameterError(f"{name} must be positive, got {getattr(self, name)!r}")
        if self.full_scale is not None:
            try:
                top = np.atleast_1d(np.asarray(self.full_scale, dtype=float))
            except (TypeError, ValueError):
                top = np.array([np.nan])
            if top.ndim != 1 or not np.all(np.isfinite(top) & (top > 0)):
                raise ParameterError(f"full_scale must be positive numbers, got {self.full_scale}")

    def inspect(
        self,
        drive: np.ndarray,
        response: np.ndarray,
        fs: float,
        *,
        prediction: np.ndarray | None = None,
        local: Local | None = None,
        full_scale: object = None,
        resolution: object = None,
    ) -> list[Finding]:
        """Every check ``response`` fails.

        Parameters
        ----------
        drive : ndarray, shape (samples, n_inputs)
            What was played.
        response : ndarray, shape (samples, n_outputs)
            What was measured.
        fs : float
            Hz.
        prediction : ndarray, shape (samples, n_outputs), optional
            The model's prediction of the response from ``drive``.
        local : Local, optional
            :meth:`predict`'s prediction from the last measurement: the shift and gain are
            checked against it (a model's own prediction of a nonlinear rig misses both by
            more than a fault would).
        full_scale : float or array_like, optional
            The converter's full scale, when ``full_scale`` is not set on the gate.
        resolution : float or array_like, optional
            The converter's step per output channel or for all, in the response's unit (a
            rig's ``resolution``): a flat stretch the prediction leaves by no more than a
            step is a quiet signal the converter rounds to one value, not a dropout.

        Returns
        -------
        list of Finding
        """
        y = np.asarray(response, dtype=float)
        k, c = y.shape
        bad = ~np.isfinite(y)
        if bad.any():
            col = int(np.flatnonzero(bad.any(axis=0))[0])
            first = int(np.flatnonzero(bad[:, col])[0])
            return [
                Finding(col, "non-finite", f"{int(bad[:, col].sum())} samples, from sample {first}")
            ]
        found = self._flat(drive, y, fs, prediction, resolution)
        scale = self.full_scale if self.full_scale is not None else full_scale
        if scale is not None:
            top = np.broadcast_to(np.asarray(scale, dtype=float), (c,)) * (1 - 1e-4)
            railed = np.abs(y) >= top
            for ch in np.flatnonzero((railed[1:] & railed[:-1]).any(axis=0)):
                found.append(
                    Finding(
                        int(ch),
                        "full-scale",
                        f"{int(railed[:, ch].sum())} samples at the converter's full scale "
                        f"{top[ch] / (1 - 1e-4):.6g}",
                    )
                )
        if prediction is not None and local is not None:
            found += self._changes(y, local, np.asarray(prediction, float), fs)
        return found

    def _flat(
        self,
        drive: np.ndarray,
        y: np.ndarray,
        fs: float,
        prediction: np.ndarray | None,
        resolution: object = None,
    ) -> list[Finding]:
        """The dead and dropped-out channels."""
        k, c = y.shape
        step = np.zeros(c)
        reference = np.zeros_like(y) if prediction is None else np.asarray(prediction, float)
        if resolution is not None and prediction is not None:
            step = np.broadcast_to(np.asarray(resolution, dtype=float), (c,))
        # How much the response is expected to move at each sample: the prediction's steps,
        # or without a model the drive's (a held drive holds a static rig's response too).
        if prediction is not None:
            motion = np.abs(np.diff(np.asarray(prediction, dtype=float), axis=0))
            what, quiet = "the model predicts it moves", QUIET
        else:
            steps = np.abs(np.diff(np.asarray(drive, dtype=float), axis=0)).max(axis=1)
            motion = np.repeat(steps[:, None], c, axis=1)
            what, quiet = "the drive moves", DRIVE_QUIET
        typical = motion.mean(axis=0) if k > 1 else np.zeros(c)
        if prediction is None and drive.shape[1] > 1:
            # Which inputs reach which output is not known without a model: an output the
            # moving input does not reach may be still (a loopback's silence).
            typical = np.where(np.all(y == y[:1], axis=0), typical, 0.0)
        shortest = max(4, int(round(self.dropout * fs)))
        # Where every input holds the value it had the sample before.
        held = np.r_[False, np.all(drive[1:] == drive[:-1], axis=1)]
        found = []
        for ch in range(c):
            if typical[ch] == 0:
                continue  # nothing expected to move: a still response is right
            x = y[:, ch]
            if np.all(x == x[0]):
                found.append(Finding(ch, "dead", f"every sample is {x[0]:.6g} while {what}"))
                continue
            for a, b in _runs(x[1:] == x[:-1], shortest - 1):
                # Equal neighbours a..b-1: samples a..b hold one value, steps a..b-1 are 0.
                if a == 0 and b < k // 2:
                    continue  # the rig's latency, or its rest before the response arrives
                if b == k - 1 and b - a < LATE * fs:
                    continue  # a record cut short by a latency longer than the model's
                if step[ch] > 0 and np.abs(reference[a : b + 1, ch] - x[a]).max() <= step[ch]:
                    continue  # a signal within the converter's step of one value: rounded
                if held[a + 1 : b].all():
                    # The drive holds one value over samples a..b-1 (at a limit, say; the
                    # response answers its move a sample late): a settled rig holds too.
                    continue
                if motion[a:b, ch].mean() >= quiet * typical[ch]:
                    found.append(
                        Finding(
                            ch,
                            "dropout",
                            f"{b - a + 1} samples of {x[a]:.6g} from sample {a} "
                            f"({a / fs:.3f} s) while {what}",
                        )
                    )
                    break
        return found

    def _changes(self, y: np.ndarray, near: Local, clean: np.ndarray, fs: float) -> list[Finding]:
        """A shift or a gain of the measurement against the prediction from the last one.

        The model may miss the change of drive's response by up to 2x (what an iteration
        tolerates), or by :data:`MISS_FACTOR` times its miss of the last measurement: the
        gain's band is widened by the change's share of the prediction times that, and the
        shift is placed only while the change is at most :data:`SHIFT_SHARE` of it.
        """
        found = []
        local, change = near.expected, near.change
        share = _rms_ratio(change, local)
        tolerance = max(1.0, self.lag * fs)
        # A latency moves the record against both the prediction from the last run and the
        # last measurement itself; a model's error moves one of them (a poor model's response
        # to the change looks shifted, and so does a changed drive's response).
        if share.max() <= SHIFT_SHARE:
            lags = [shift_of(y, ref, fs, band=clean) for ref in (local, local - change)]
            if all(lag is not None and abs(lag) > tolerance for lag in lags):
                if abs(lags[0] - lags[1]) <= tolerance:  # type: ignore[operator]
                    found.append(
                        Finding(
                            None,
                            "latency",
                            f"the response is shifted {lags[0]:+.0f} samples from the last "
                            f"run's (tolerance {tolerance:.0f})",
                        )
                    )
        bound = 10 ** (self.gain_db / 20)
        gains = gains_of(y, local, 1 - 1 / bound)
        width = share * np.maximum(1.0, MISS_FACTOR * near.miss)
        low, high = 1 / bound - width, bound + width
        # A sensor's gain moves the record against the model's own prediction too, the same
        # way; a change the model cannot see (a drive's content outside the band it was
        # identified in, which the rig plays all the same) moves only the first.
        own = gains_of(y, clean, 1 - 1 / bound)
        half = 10 ** (self.gain_db / 40)
        agrees = np.where(gains > 1, own > half, own < 1 / half)
        for ch in np.flatnonzero(
            np.isfinite(gains) & ((gains < low) | (gains > high)) & np.isfinite(own) & agrees
        ):
            told = f"{20 * np.log10(gains[ch]):+.1f} dB" if gains[ch] > 0 else "sign-flipped"
            found.append(
                Finding(
                    int(ch),
                    "gain",
                    f"its gain moved {told} from the last run's (tolerance ±{self.gain_db:g} "
                    f"dB, wider by {100 * width[ch]:.0f} % for the change of drive)",
                )
            )
        return found

    @staticmethod
    def predict(
        model: FirModel, drive: np.ndarray, last: tuple[np.ndarray, np.ndarray] | None = None
    ) -> tuple[np.ndarray, Local | None]:
        """The responses expected of ``drive``: the model's, and the last measurement plus
        the model's response to the change of drive (a linear model of a nonlinear rig
        predicts a change well, the whole response less so), with how well the model
        predicted the last measurement.

        Parameters
        ----------
        model : FirModel
        drive : ndarray, shape (samples, n_inputs)
        last : (ndarray, ndarray), optional
            The drive and response of the last measurement that passed.

        Returns
        -------
        prediction : ndarray, shape (samples, n_outputs)
        local : Local or None
            None without ``last`` (or when its drive was zero).
        """
        prediction = model.simulate(drive)
        if last is None or not np.any(last[0]) or last[0].shape != drive.shape:
            return prediction, None
        change = model.simulate(drive - last[0])
        # The model is linear: its prediction of the last drive is this one's less the change's.
        miss = _rms_ratio(last[1] - (prediction - change), last[1])
        return prediction, Local(last[1] + change, change, miss)

    def acquire(
        self,
        rig: Rig,
        drive: np.ndarray,
        *,
        model: FirModel | None = None,
        last: tuple[np.ndarray, np.ndarray] | None = None,
        what: str = "the run",
    ) -> tuple[np.ndarray, dict]:
        """``rig.run(drive)``, acquired again while the response fails a check.

        Parameters
        ----------
        rig : Rig
        drive : ndarray, shape (samples, n_inputs)
        model : FirModel, optional
            The model that predicts the response (see :meth:`predict`).
        last : (ndarray, ndarray), optional
            The drive and response of the last measurement that passed: with a model, the
            shift and gain are checked against the prediction from it.
        what : str
            For the message.

        Returns
        -------
        response : ndarray, shape (samples, n_outputs)
        record : dict
            ``retries`` (acquisitions made again) and ``failed`` (what each failed one
            found).

        Raises
        ------
        DaqError
            Every acquisition failed; the message names the channel and the check.
        """
        fs = float(rig.fs)
        prediction, local = (None, None) if model is None else self.predict(model, drive, last)
        failed: list[list[str]] = []
        for attempt in range(int(self.retries) + 1):
            y = as_signal(rig.run(drive), "response", rig.n_outputs)
            if y.shape[0] != drive.shape[0]:
                return y, {"retries": attempt, "failed": failed}  # the caller refuses it
            findings = self.inspect(
                drive,
                y,
                fs,
                prediction=prediction,
                local=local,
                full_scale=getattr(rig, "full_scale", None),
                resolution=getattr(rig, "resolution", None),
            )
            if not findings:
                return y, {"retries": attempt, "failed": failed}
            failed.append([str(f) for f in findings])
        names = list(getattr(rig, "output_names", ()))
        first = findings[0]
        channel = (
            f" ({names[first.channel]})"
            if first.channel is not None and first.channel < len(names)
            else ""
        )
        raise DaqError(
            f"{what}'s measurement failed the gate {len(failed)} times, last: {first}{channel}"
            + (f"; and {len(findings) - 1} more" if len(findings) > 1 else "")
            + ". Check the rig's sensors and DAQ; the thresholds are dfid.MeasurementGate's"
        )


#: The gate :func:`dfid.replicate`, campaigns and identifications use unless told otherwise.
DEFAULT_GATE = MeasurementGate()
