"""The thesis's DAQ: a Digilent Analog Discovery 2 through ``dwfpy`` (needs WaveForms)."""

from __future__ import annotations

from collections.abc import Sequence
from types import ModuleType

import numpy as np

from .._arrays import positive_float
from ..exceptions import DaqError, DriveLimitError, ParameterError
from ..limits import DriveLimits
from ..rig import checked_drive
from .base import driver_available, load_driver

__all__ = ["AnalogDiscoveryRig", "available"]

_CHUNK = 4096  # samples pushed to the generator per status poll


_HINT = "AnalogDiscoveryRig needs dwfpy and Digilent WaveForms (pip install dwfpy)"


def available() -> bool:
    """Whether ``dwfpy`` and the WaveForms runtime can be loaded here."""
    return driver_available("dwfpy")


def _channels(given: Sequence[int], name: str) -> tuple[int, ...]:
    chans = tuple(int(c) for c in given)
    if not chans or len(set(chans)) != len(chans) or not all(c in (0, 1) for c in chans):
        raise ParameterError(f"{name} must be distinct channels among 0 and 1, got {given}")
    return chans


class AnalogDiscoveryRig:
    """The generator plays the drive in *play* mode while the scope *records* (thesis 7.2.1).

    The generator streams the drive (volts) sample by sample at ``fs`` and starts on the
    scope's trigger, so both run from one start; the scope records as many samples as the
    drive has. Any sample the device reports lost or corrupted, on either side, fails the
    run with :class:`~dfid.exceptions.DaqError` rather than return a record with a gap.

    Parameters
    ----------
    fs : float
        Sample rate of drive and record (Hz).
    awg : sequence of int
        Generator channels (0, 1) that the drive's columns go to.
    scope : sequence of int
        Scope channels (0, 1) recorded.
    amplitude : float
        The generator's full scale (V); the drive is sent normalised to it.
    scope_range : float
        The scope's input range (V peak to peak).
    limits : DriveLimits, optional
        Default ±3.5 V, the thesis's soft limit protecting the amplifier.
    serial_number : str, optional
        Which device, when several are connected.
    backend : module, optional
        Stands in for ``dwfpy`` (tests pass a fake).
    """

    def __init__(
        self,
        fs: float = 12_000.0,
        *,
        awg: Sequence[int] = (0,),
        scope: Sequence[int] = (0,),
        amplitude: float = 5.0,
        scope_range: float = 5.0,
        limits: DriveLimits | None = None,
        serial_number: str | None = None,
        backend: ModuleType | None = None,
    ) -> None:
        self.fs = positive_float(fs, "fs")
        self.awg = _channels(awg, "awg")
        self.scope = _channels(scope, "scope")
        self.amplitude = positive_float(amplitude, "amplitude")
        self.scope_range = positive_float(scope_range, "scope_range")
        self.full_scale = self.scope_range  # the measurement gate's: railed at the range
        self.limits = DriveLimits(min=-3.5, max=3.5) if limits is None else limits
        self.serial_number = serial_number
        self._dwf = load_driver("dwfpy", _HINT) if backend is None else backend
        self.n_inputs = len(self.awg)
        self.n_outputs = len(self.scope)
        self.input_names = tuple(f"W{c + 1}" for c in self.awg)
        self.input_units = ("V",) * self.n_inputs
        self.output_names = tuple(f"C{c + 1}" for c in self.scope)
        self.output_units = ("V",) * self.n_outputs

    def __repr__(self) -> str:
        return f"AnalogDiscoveryRig(fs={self.fs:g}, awg={list(self.awg)}, scope={list(self.scope)})"

    def run(self, drive: object) -> np.ndarray:
        """Play ``drive`` on the generator and record the scope.

        Parameters
        ----------
        drive : array_like, shape (samples, n_inputs)
            Volts.

        Returns
        -------
        ndarray, shape (samples, n_outputs)
            Volts.

        Raises
        ------
        DriveLimitError
            The drive exceeds ``limits`` (or the generator's ``amplitude``); nothing played.
        DaqError
            The device failed or lost samples.
        """
        u = checked_drive(drive, self.n_inputs, self.limits, self.fs)
        if np.abs(u).max() > self.amplitude:
            raise DriveLimitError(
                f"the drive reaches {np.abs(u).max():.3g} V, beyond the generator's "
                f"{self.amplitude:g} V full scale and was not played"
            )
        dwf = self._dwf
        try:
            return self._play_record(dwf, u)
        except dwf.WaveformsError as exc:
            raise DaqError(f"the Analog Discovery failed: {exc}") from exc

    def _play_record(self, dwf: ModuleType, u: np.ndarray) -> np.ndarray:
        k = u.shape[0]
        normalised = u / self.amplitude
        with dwf.AnalogDiscovery2(serial_number=self.serial_number) as device:
            scope = device.analog_input
            for ch in self.scope:
                scope.setup_channel(ch, range=self.scope_range)
            nodes, sent = [], []
            for col, ch in enumerate(self.awg):
                channel = device.analog_output[ch]
                channel.setup("play", frequency=self.fs, amplitude=self.amplitude)
                channel.trigger.source = dwf.TriggerSource.ANALOG_IN
                node = channel[0]
                first = np.ascontiguousarray(normalised[:_CHUNK, col])
                node.set_data_samples(first.tolist())
                channel.configure(start=True)
                nodes.append(node)
                sent.append(first.size)

            def feed(_recorder) -> bool:
                for col, node in enumerate(nodes):
                    free, lost, corrupted = node.play_status()
                    if lost or corrupted:
                        raise DaqError(
                            f"generator channel {self.awg[col]} lost {lost} and corrupted "
                            f"{corrupted} samples"
                        )
                    n = min(free, k - sent[col])
                    if n > 0:
                        chunk = np.ascontiguousarray(normalised[sent[col] : sent[col] + n, col])
                        node.set_play_samples(np.ctypeslib.as_ctypes(chunk))
                        sent[col] += n
                return True

            recorder = scope.record(sample_rate=self.fs, length=k / self.fs, configure=True)
            recorder.record(feed)
            if recorder.lost_samples or recorder.corrupted_samples:
                raise DaqError(
                    f"the scope lost {recorder.lost_samples} and corrupted "
                    f"{recorder.corrupted_samples} samples"
                )
            if min(sent) < k:
                raise DaqError(f"the generator was fed {min(sent)} of {k} samples")
            cols = [np.asarray(recorder.channels[ch].data_samples, float) for ch in self.scope]
        y = np.column_stack(cols)
        if y.shape != (k, self.n_outputs):
            raise DaqError(f"the scope returned shape {y.shape}, not {(k, self.n_outputs)}")
        return y
