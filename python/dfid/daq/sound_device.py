"""A sound card as a rig, through ``sounddevice`` (needs the system PortAudio library)."""

from __future__ import annotations

import threading
from collections.abc import Sequence
from types import ModuleType

import numpy as np

from .._arrays import positive_float
from ..exceptions import DaqError, ParameterError
from ..limits import DriveLimits
from ..rig import checked_drive
from .base import driver_available, load_driver
from .loopback import breaks

__all__ = ["SoundDeviceRig", "available"]


_HINT = (
    "SoundDeviceRig needs the sounddevice package and the PortAudio library "
    "(pip install sounddevice; Debian: apt-get install libportaudio2)"
)


def available() -> bool:
    """Whether ``sounddevice`` and PortAudio can be loaded here."""
    return driver_available("sounddevice")


def _xrun(status) -> bool:
    """Whether a PortAudio callback's flags say a buffer ran dry or over."""
    return bool(
        status.input_underflow
        or status.input_overflow
        or status.output_underflow
        or status.output_overflow
    )


def pulse_rate() -> float | None:
    """The rate (Hz) of the PulseAudio server's default sink, from ``pactl``; None where no
    server answers (or ``pactl`` is missing)."""
    import shutil
    import subprocess

    if shutil.which("pactl") is None:
        return None
    try:
        info = subprocess.run(["pactl", "info"], capture_output=True, text=True, timeout=5)
        sinks = subprocess.run(
            ["pactl", "list", "short", "sinks"], capture_output=True, text=True, timeout=5
        )
    except (OSError, subprocess.TimeoutExpired):
        return None
    if info.returncode or sinks.returncode:
        return None
    default = next(
        (
            line.split(":", 1)[1].strip()
            for line in info.stdout.splitlines()
            if line.startswith("Default Sink:")
        ),
        None,
    )
    for line in sinks.stdout.splitlines():
        fields = line.split("\t")
        if len(fields) >= 4 and fields[1] == default:
            for word in fields[3].split():
                if word.endswith("Hz") and word[:-2].isdigit():
                    return float(word[:-2])
    return None


def _channels(given: Sequence[int], name: str) -> tuple[int, ...]:
    chans = tuple(int(c) for c in given)
    if not chans or len(set(chans)) != len(chans) or min(chans) < 1:
        raise ParameterError(f"{name} must be distinct channel numbers from 1, got {given}")
    return chans


class SoundDeviceRig:
    """Play a drive on sound-card outputs and record inputs in the same stream.

    The way to reproduce chapter 7 at a desk: a speaker on an output, a microphone on an
    input. The drive is in sound-card full-scale units (±1); the response likewise.
    One duplex stream per run, so playback and recording share the card's clock; the card's
    own input-output latency stays in the record (align it, or iterate with the model in the
    loop, see :mod:`dfid.acoustic`). Tested against a real PulseAudio server (a null sink
    looped to its monitor, through PortAudio's ALSA plugin).

    Parameters
    ----------
    fs : float
        Sample rate (Hz); the card must support it. Through a PulseAudio server (the
        default device, or ``"pulse"``), it must be the server's own rate, which is asked of
        ``pactl``: a rate the server resamples is refused here.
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
    preroll : float
        Silence played before each drive (s), while the stream settles: the stream's
        start-up xruns fall in it, and the record starts at the drive's first frame.
    timeout : float
        How long past the record's own length a run may take (s) before the card is taken
        for stuck (``DaqError``).
    loopback : (int, int) or sequence of them, optional
        ``(speaker, input)``: an input wired straight to one of the speakers' outputs (a
        cable, or a server's monitor), recorded with every run. An acquisition whose loopback
        the drive does not explain (:func:`dfid.daq.loopback.breaks`: frames dropped or
        repeated, or silence, which PulseAudio on a busy machine gives without flagging an
        xrun) is replayed like an xrun. The input may be one of ``mics``. A loopback is
        checked only while its speaker plays: for drives that play one speaker at a time
        (:func:`dfid.acoustic.identify_paths`), give one pair per speaker. Without one, only
        what PortAudio flags is caught.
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
        preroll: float = 0.5,
        timeout: float = 10.0,
        loopback: tuple[int, int] | Sequence[tuple[int, int]] | None = None,
        backend: ModuleType | None = None,
    ) -> None:
        self.fs = positive_float(fs, "fs")
        self.speakers = _channels(speakers, "speakers")
        self.mics = _channels(mics, "mics")
        self.device = device
        self.limits = DriveLimits(min=-0.9, max=0.9) if limits is None else limits
        self.full_scale = 1.0  # the measurement gate's: a record at ±1 has railed
        self.latency = latency
        if isinstance(retries, bool) or not isinstance(retries, int) or retries < 0:
            raise ParameterError(f"retries must be a whole number ≥ 0, got {retries!r}")
        self.retries = retries
        self.timeout = positive_float(timeout, "timeout")
        if not (isinstance(preroll, (int, float)) and 0 <= preroll < 60):
            raise ParameterError(f"preroll must be 0-60 s, got {preroll!r}")
        self.preroll = float(preroll)
        self.loopback = _loopbacks(loopback, self.speakers)
        self.last_retries = 0
        self._sd = load_driver("sounddevice", _HINT) if backend is None else backend
        if backend is None and device in (None, "pulse", "default"):
            server = pulse_rate()
            if server is not None and server != self.fs:
                raise ParameterError(
                    f"the PulseAudio server plays at {server:g} Hz: fs={self.fs:g} would be "
                    f"resampled, which PulseAudio's ALSA plugin does wrongly (records off by a "
                    f"percent, or silent). Use fs={server:g}, or set the server's rate"
                )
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
            PortAudio failed, or in every one of ``1 + retries`` acquisitions a buffer over-
            or underran (the record has a gap), the record held values that are not numbers,
            or every input was silent while the drive played.
        """
        u = checked_drive(drive, self.n_inputs, self.limits, self.fs)
        data = u.astype(np.float32)
        self.last_retries = 0
        while True:
            y, gaps = self._acquire(data)
            if not gaps and np.any(data) and not np.any(y):
                # PulseAudio under load hands over silence for a whole stream, flagged as
                # nothing: a drive played is never measured as all zeros.
                gaps = ["silence on every input while the drive played"]
            if not gaps:
                return y.astype(np.float64)
            if self.last_retries == self.retries:
                raise DaqError(
                    f"the stream dropped samples in all {self.retries + 1} acquisitions "
                    f"(last: {'; '.join(gaps[:3])}); the record would have a gap: close other "
                    "audio programs, raise latency, or play at the server's own rate"
                )
            self.last_retries += 1

    def _acquire(self, data: np.ndarray) -> tuple[np.ndarray, list[str]]:
        """One duplex stream: ``preroll`` seconds of silence, then ``data``; returns what was
        recorded from the drive's first frame on (as many frames) and the xruns that broke it.

        PortAudio flags every callback in which a buffer ran dry or over. While a stream
        starts, ALSA's PulseAudio plugin flags under- and overruns in every callback for up
        to a few hundred milliseconds: during the silence they only lengthen the latency that
        the alignment takes out. A flag on a callback that carries the drive is a gap.
        """
        sd = self._sd
        pre = int(round(self.preroll * self.fs))
        n = data.shape[0]
        total = pre + n
        outs = [c - 1 for c in self.speakers]
        ins = [c - 1 for c in self.mics]
        ins += [c - 1 for _, c in self.loopback]
        y = np.zeros((total, len(ins)), np.float32)
        played = [0]
        events: list[tuple[int, object]] = []
        finished = threading.Event()

        def callback(indata, outdata, frames, time, status) -> None:
            i = played[0]
            if status and i + frames > pre:
                events.append((i - pre, status))
            k = max(0, min(frames, total - i))
            outdata.fill(0)
            if k:
                lo = max(i, pre)
                if lo < i + k:
                    outdata[lo - i : k, outs] = data[lo - pre : i + k - pre]
                y[i : i + k] = indata[:k, ins]
            played[0] = i + frames
            if played[0] >= total:
                raise sd.CallbackStop

        try:
            stream = sd.Stream(
                samplerate=self.fs,
                device=self.device,
                channels=(max(ins) + 1, max(self.speakers)),
                dtype="float32",
                latency=self.latency,
                callback=callback,
                finished_callback=finished.set,
            )
            with stream:
                if not finished.wait(total / self.fs + self.timeout):
                    raise DaqError(
                        f"the sound card delivered {played[0]} of {total} frames and then stopped"
                    )
        except sd.PortAudioError as exc:
            raise DaqError(f"the sound card failed: {exc}") from exc
        except ValueError as exc:  # sounddevice's word for a device or setting it lacks
            raise DaqError(
                f"the sound card cannot be opened as asked: {exc} (sounddevice.query_devices() "
                "lists the devices)"
            ) from exc
        if not np.isfinite(y).all():  # a driver that handed over an unfilled buffer
            return y[pre:, : self.n_outputs], ["samples that are not numbers in the record"]
        gaps = [f"{s} at frame {max(i, 0)}" for i, s in events if _xrun(s)]
        for k, (speaker, _) in enumerate(self.loopback):
            drive = data[:, self.speakers.index(speaker)]
            gaps += breaks(drive, y[pre:, self.n_outputs + k], self.fs)
        return y[pre:, : self.n_outputs], gaps


def _loopbacks(value: object, speakers: tuple[int, ...]) -> tuple[tuple[int, int], ...]:
    """``loopback`` as ``(speaker, input)`` pairs (none for None), each checked."""
    if value is None:
        return ()
    seq = value if isinstance(value, (tuple, list)) else None
    pairs: list[object]
    if seq is not None and len(seq) == 2 and all(isinstance(c, int) for c in seq):
        pairs = [seq]
    else:
        pairs = list(seq) if seq else [None]
    out = []
    for pair in pairs:
        if not (
            isinstance(pair, (tuple, list))
            and len(pair) == 2
            and all(isinstance(c, int) and not isinstance(c, bool) for c in pair)
            and pair[0] in speakers
            and pair[1] >= 1
        ):
            raise ParameterError(
                f"loopback must be (speaker, input), or a list of them: one of the speakers "
                f"{list(speakers)} and an input channel number from 1; got {value!r}"
            )
        out.append((int(pair[0]), int(pair[1])))
    return tuple(out)
