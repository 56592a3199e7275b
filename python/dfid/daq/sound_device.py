"""A sound card as a rig, through ``sounddevice`` (needs the system PortAudio library)."""

from __future__ import annotations

from collections.abc import Sequence
from types import ModuleType

import numpy as np

from .._arrays import positive_float
from ..exceptions import DaqError, ParameterError
from ..limits import DriveLimits
from ..rig import checked_drive
from .base import driver_available, load_driver

__all__ = ["SoundDeviceRig", "available"]


_HINT = (
    "SoundDeviceRig needs the sounddevice package and the PortAudio library "
    "(pip install sounddevice; Debian: apt-get install libportaudio2)"
)


def available() -> bool:
    """Whether ``sounddevice`` and PortAudio can be loaded here."""
    return driver_available("sounddevice")


def _channels(given: Sequence[int], name: str) -> tuple[int, ...]:
    chans = tuple(int(c) for c in given)
    if not chans or len(set(chans)) != len(chans) or min(chans) < 1:
        raise ParameterError(f"{name} must be distinct channel numbers from 1, got {given}")
    return chans


class SoundDeviceRig:
    """Play a drive on sound-card outputs and record inputs in the same stream.

    The way to reproduce chapter 7 at a desk: a speaker on an output, a microphone on an
    input. The drive is in sound-card full-scale units (±1); the response likewise.
    One ``playrec`` call per run, so playback and recording share the card's clock; the
    card's own input-output latency stays in the record (align it, or iterate with the model
    in the loop, see :mod:`dfid.acoustic`).

    Parameters
    ----------
    fs : float
        Sample rate (Hz); the card must support it.
    speakers : sequence of int
        Output channel numbers (from 1) that the drive's columns go to.
    mics : sequence of int
        Input channel numbers (from 1) recorded, in the response's column order.
    device : int or str, optional
        A PortAudio device (``sounddevice.query_devices()``); default the system's.
    limits : DriveLimits, optional
        Default ±0.9 full scale, below the card's clipping.
    latency : str or float
        PortAudio's suggested latency, ``"high"`` by default: a drive file is played
        whole, so reliability matters and delay does not (it is aligned away).
    retries : int
        Acquisitions replayed when the stream over- or underran (the record would have a
        gap) before :meth:`run` gives up with ``DaqError``. ``last_retries`` says how many
        the last run needed.
    backend : module, optional
        Stands in for ``sounddevice`` (tests pass a fake).
    """

    def __init__(
        self,
        fs: float = 48_000.0,
        *,
        speakers: Sequence[int] = (1,),
        mics: Sequence[int] = (1,),
        device: int | str | None = None,
        limits: DriveLimits | None = None,
        latency: str | float = "high",
        retries: int = 3,
        backend: ModuleType | None = None,
    ) -> None:
        self.fs = positive_float(fs, "fs")
        self.speakers = _channels(speakers, "speakers")
        self.mics = _channels(mics, "mics")
        self.device = device
        self.limits = DriveLimits(min=-0.9, max=0.9) if limits is None else limits
        self.latency = latency
        if isinstance(retries, bool) or not isinstance(retries, int) or retries < 0:
            raise ParameterError(f"retries must be a whole number ≥ 0, got {retries!r}")
        self.retries = retries
        self.last_retries = 0
        self._sd = load_driver("sounddevice", _HINT) if backend is None else backend
        self.n_inputs = len(self.speakers)
        self.n_outputs = len(self.mics)
        self.input_names = tuple(f"out {c}" for c in self.speakers)
        self.input_units = ("FS",) * self.n_inputs
        self.output_names = tuple(f"in {c}" for c in self.mics)
        self.output_units = ("FS",) * self.n_outputs

    def __repr__(self) -> str:
        return (
            f"SoundDeviceRig(fs={self.fs:g}, speakers={list(self.speakers)}, "
            f"mics={list(self.mics)}, device={self.device!r})"
        )

    def run(self, drive: object) -> np.ndarray:
        """Play ``drive`` and record, blocking until done.

        Parameters
        ----------
        drive : array_like, shape (samples, n_inputs)
            Full-scale units.

        Returns
        -------
        ndarray, shape (samples, n_outputs)

        Raises
        ------
        DriveLimitError
            The drive exceeds ``limits``; nothing was played.
        DaqError
            PortAudio failed, or a buffer over- or underran (the record has a gap) in every
            one of ``1 + retries`` acquisitions.
        """
        u = checked_drive(drive, self.n_inputs, self.limits, self.fs)
        sd = self._sd
        data = u.astype(np.float32)
        self.last_retries = 0
        while True:
            try:
                y = sd.playrec(
                    data,
                    samplerate=self.fs,
                    input_mapping=list(self.mics),
                    output_mapping=list(self.speakers),
                    device=self.device,
                    dtype="float32",
                    blocking=True,
                    latency=self.latency,
                )
                status = sd.get_status()
            except sd.PortAudioError as exc:
                raise DaqError(f"the sound card failed: {exc}") from exc
            if not (status.input_overflow or status.output_underflow):
                break
            if self.last_retries == self.retries:
                raise DaqError(
                    f"the stream dropped samples in all {self.retries + 1} acquisitions "
                    f"({status}); the record would have a gap: close other audio programs or "
                    "raise latency"
                )
            self.last_retries += 1
        y = np.asarray(y, dtype=np.float64)
        if y.shape != (u.shape[0], self.n_outputs):
            raise DaqError(f"the card returned shape {y.shape}, not {(u.shape[0], self.n_outputs)}")
        return y
