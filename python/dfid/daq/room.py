"""A simulated anechoic chamber: loudspeakers and microphones behind a USB DAQ (thesis 7.2.1).

The chain, in the order a sample travels it:

1. waveform generator: weak 2nd/3rd-harmonic distortion, hard clipping at its ±5 V range;
2. amplifier: fixed voltage gain;
3. loudspeaker (a sealed-box woofer like the Dayton DC160S-8): 2nd-order high-pass at its
   32 Hz resonance, flat to about 2 kHz, 2nd-order roll-off above; sound pressure at 1 m per
   volt at the terminals;
4. free field: each speaker-to-microphone path is a fractional delay ``r / c`` with ``1 / r``
   spreading, weighted by the microphone's directivity at the angle of arrival; optional weak
   wall reflections as image sources of a shoebox chamber;
5. acoustic noise floor (15.5 dB SPL, the chamber's measured level);
6. microphone and conditioner: sensitivity and gain, 20 Hz high-pass, 5 kHz anti-alias band;
7. DAQ timing: each acquisition starts an unknown latency after the generator, and the
   recording clock runs ``drift_ppm`` fast or slow; both are drawn from the seed;
8. ADC: clipping at its range and 14-bit quantisation.

Drives are in volts at the generator, responses in volts at the ADC.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from .._arrays import positive_float, rng_from
from .._lazy import lazy
from ..alignment import HALF_TAPS, resample, sinc_kernel
from ..exceptions import ParameterError
from ..limits import DriveLimits
from ..models import FirModel
from ..rig import checked_drive
from .layout import Layout, image_sources, resolve

if TYPE_CHECKING:
    from scipy import signal as sps
else:
    sps = lazy("scipy.signal")

__all__ = ["CONFIGURATIONS", "AcousticRoom"]

#: Table 7.1: (speakers, microphones) of each configuration of the room.
CONFIGURATIONS = {
    "SISO": ((0,), (0,)),
    "SIMO": ((0,), (0, 1)),
    "MISO": ((0, 1), (0,)),
    "MIMO": ((0, 1), (0, 1)),
}

SPEED_OF_SOUND = 343.0  # m/s at 20 °C
P_REF = 20e-6  # Pa, 0 dB SPL


def _filters(
    fs: float, resonance: float, resonance_q: float, rolloff: float, rolloff_q: float
) -> tuple[np.ndarray, np.ndarray]:
    """The speaker's band (its resonance's high-pass and its roll-off) and the microphone
    chain's (a 20 Hz high-pass and the anti-alias low-pass), as second-order sections."""
    nyquist = fs / 2
    for name, f in (("resonance", resonance), ("rolloff", rolloff)):
        if not 0 < f < nyquist:
            raise ParameterError(f"{name} must be in (0, {nyquist:g}) Hz, got {f}")
    speaker = np.vstack(
        [
            _biquad("highpass", resonance, resonance_q, fs),
            _biquad("lowpass", rolloff, rolloff_q, fs),
        ]
    )
    anti_alias = min(5000.0, 0.45 * fs)
    mic = np.vstack(
        [
            sps.butter(1, 20.0, "highpass", fs=fs, output="sos"),
            sps.butter(4, anti_alias, "lowpass", fs=fs, output="sos"),
        ]
    )
    return speaker, mic


class AcousticRoom:
    """Loudspeakers and microphones in an anechoic chamber behind a USB DAQ (thesis 7.2).

    Implements the :class:`~dfid.Rig` protocol: :meth:`run` plays a drive (volts at the
    waveform generator, shape ``(samples, n_inputs)``) and returns what the DAQ recorded
    (volts at the ADC, shape ``(samples, n_outputs)``). The whole chain is in the module
    docstring of :mod:`dfid.daq.room`.

    Parameters
    ----------
    layout : {"unshifted", "shifted"} or Layout
        Presets after Fig 7.6, or explicit positions.
    speakers, mics : sequence of int, optional
        Which speakers are driven and which microphones recorded (default all): ``speakers=[0],
        mics=[0, 1]`` is the SIMO configuration.
    fs : float
        Sample rate of drive and recording (Hz).
    seed : int or numpy.random.Generator, optional
        Seeds the noise, each acquisition's latency and the clock drift.
    amp_gain : float
        Amplifier voltage gain (V/V).
    speaker_sensitivity : float
        Sound pressure at 1 m on axis per volt at the speaker terminals (Pa/V); 0.158 is the
        DC160S-8's 87 dB SPL at 2.83 V.
    resonance, resonance_q : float
        The sealed box's resonance (Hz) and its Q: the response falls at 12 dB/octave below.
    rolloff, rolloff_q : float
        Where the cone stops being a piston (Hz) and the Q of that 2nd-order roll-off.
    mic_sensitivity : float
        V/Pa (45 mV/Pa for the PCB 130D20).
    conditioner_gain : float
        Voltage gain of the signal conditioner.
    directivity : float
        Microphone pattern ``(1 - a) + a cos θ`` with ``a = directivity`` in [0, 1]:
        0 is omnidirectional, 0.5 cardioid.
    generator_range : float
        The waveform generator clips at ±this (V).
    soft_limit : float
        The rig's :class:`~dfid.DriveLimits` amplitude (V): drives beyond it are refused
        before play, as the thesis's 3.5 V protection of the amplifier.
    harmonics_db : float
        Level of the generator's 2nd and 3rd harmonics relative to the fundamental for a 1 V
        sine (dB); they scale with amplitude as a static polynomial's do.
    noise_spl : float, optional
        Acoustic noise floor at the microphones (dB SPL, broadband); None for none.
    adc_bits : int, optional
        ADC resolution; None for an ideal converter.
    adc_range : float
        The ADC records ±this (V) and clips beyond.
    max_latency : float
        Each acquisition starts uniformly 0 to this many seconds late.
    drift_ppm : float
        The recording clock's rate error is drawn once, uniformly in ±this (parts per million).
    reflection : float
        Pressure reflection coefficient of the chamber walls (0: anechoic).
    reflection_order : int
        Image-source order of the reflections.
    temperature : float
        Air temperature (°C), for the speed of sound.

    Attributes
    ----------
    limits : DriveLimits
        ±``soft_limit`` on every speaker; :func:`dfid.replicate` honours it.
    free_field : ndarray, shape (n_outputs, n_inputs, taps)
        The propagation alone: pressure at each microphone per pascal at 1 m on the speaker's
        axis, including directivity and reflections.
    drift : float
        The recording clock's rate error drawn for this device (a fraction, not ppm).
    full_scale : float
        The ADC's range (V): two samples in a row there are a railed converter to the
        measurement gate.
    resolution : float or None
        The ADC's step (V), which the measurement gate reads; None without ``adc_bits``.
    last_latency : float or None
        The start latency of the last acquisition (s).
    """

    def __init__(
        self,
        layout: str | Layout = "unshifted",
        *,
        speakers: Sequence[int] | None = None,
        mics: Sequence[int] | None = None,
        fs: float = 12_000.0,
        seed: int | np.random.Generator | None = None,
        amp_gain: float = 5.0,
        speaker_sensitivity: float = 0.158,
        resonance: float = 32.0,
        resonance_q: float = 0.7,
        rolloff: float = 2200.0,
        rolloff_q: float = 0.8,
        mic_sensitivity: float = 0.045,
        conditioner_gain: float = 10.0,
        directivity: float = 0.3,
        generator_range: float = 5.0,
        soft_limit: float = 3.5,
        harmonics_db: float = -45.0,
        noise_spl: float | None = 15.5,
        adc_bits: int | None = 14,
        adc_range: float = 2.5,
        max_latency: float = 0.005,
        drift_ppm: float = 5.0,
        reflection: float = 0.0,
        reflection_order: int = 1,
        temperature: float = 20.0,
    ) -> None:
        self.layout_name, self.layout = resolve(layout)
        layout = self.layout
        self.speakers = _selection(speakers, layout.speakers.shape[0], "speakers")
        self.mics = _selection(mics, layout.mics.shape[0], "mics")
        self.fs = positive_float(fs, "fs")
        self.amp_gain = positive_float(amp_gain, "amp_gain")
        self.speaker_sensitivity = positive_float(speaker_sensitivity, "speaker_sensitivity")
        self.mic_sensitivity = positive_float(mic_sensitivity, "mic_sensitivity")
        self.conditioner_gain = positive_float(conditioner_gain, "conditioner_gain")
        self.directivity = float(directivity)
        if not 0.0 <= self.directivity <= 1.0:
            raise ParameterError(f"directivity must be in [0, 1], got {directivity}")
        self.generator_range = positive_float(generator_range, "generator_range")
        self.soft_limit = positive_float(soft_limit, "soft_limit")
        if self.soft_limit > self.generator_range:
            raise ParameterError("soft_limit exceeds the generator's range")
        self.harmonics_db = float(harmonics_db)
        self.noise_spl = None if noise_spl is None else float(noise_spl)
        if adc_bits is not None and not 2 <= int(adc_bits) <= 32:
            raise ParameterError(f"adc_bits must be in 2..32, got {adc_bits}")
        self.adc_bits = None if adc_bits is None else int(adc_bits)
        self.adc_range = positive_float(adc_range, "adc_range")
        self.max_latency = positive_float(max_latency, "max_latency", allow_zero=True)
        drift = positive_float(drift_ppm, "drift_ppm", allow_zero=True)
        self.reflection = float(reflection)
        if not 0.0 <= self.reflection < 1.0:
            raise ParameterError(f"reflection must be in [0, 1), got {reflection}")
        if int(reflection_order) < 0:
            raise ParameterError("reflection_order must be 0 or more")
        self.reflection_order = int(reflection_order)
        self.speed_of_sound = 331.3 * np.sqrt(1.0 + float(temperature) / 273.15)
        self._speaker_sos, self._mic_sos = _filters(
            self.fs, resonance, resonance_q, rolloff, rolloff_q
        )
        self._rng = rng_from(seed)
        self.drift = self._rng.uniform(-drift, drift) * 1e-6
        self.free_field = self._propagation()
        self._propagate = FirModel(self.free_field, self.fs)

        self.n_inputs = len(self.speakers)
        self.n_outputs = len(self.mics)
        self.input_names = tuple(f"speaker {i + 1}" for i in self.speakers)
        self.input_units = ("V",) * self.n_inputs
        self.output_names = tuple(f"mic {j + 1}" for j in self.mics)
        self.output_units = ("V",) * self.n_outputs
        self.limits = DriveLimits(min=-self.soft_limit, max=self.soft_limit)
        self.full_scale = self.adc_range
        self.resolution = None if self.adc_bits is None else 2 * self.adc_range / 2**self.adc_bits
        self.last_latency: float | None = None

    def __repr__(self) -> str:
        return (
            f"AcousticRoom({self.layout_name!r}, speakers={list(self.speakers)}, "
            f"mics={list(self.mics)}, fs={self.fs:g} Hz)"
        )

    @property
    def volts_per_pascal(self) -> float:
        """ADC volts per pascal at a microphone's diaphragm, in its pass band."""
        return self.mic_sensitivity * self.conditioner_gain

    def _propagation(self) -> np.ndarray:
        """Free-field impulse responses (Pa at the mic per Pa at 1 m), shape ``(M, S, taps)``."""
        lay = self.layout
        images = image_sources(lay, self.reflection, self.reflection_order)
        delays, gains = [], []
        for j in self.mics:
            row_d, row_g = [], []
            for i in self.speakers:
                pos, amp = images[i]
                v = pos - lay.mics[j]
                r = np.linalg.norm(v, axis=1)
                cos = (v @ lay.mic_axes[j]) / r
                row_d.append(r / self.speed_of_sound * self.fs)
                row_g.append(amp * ((1 - self.directivity) + self.directivity * cos) / r)
            delays.append(row_d)
            gains.append(row_g)
        longest = max(float(d.max()) for row in delays for d in row)
        taps = int(np.ceil(longest)) + HALF_TAPS + 1
        h = np.zeros((len(self.mics), len(self.speakers), taps))
        offsets = np.arange(-HALF_TAPS + 1, HALF_TAPS + 1)
        for a, (row_d, row_g) in enumerate(zip(delays, gains, strict=True)):
            for b, (d, g) in enumerate(zip(row_d, row_g, strict=True)):
                base = np.floor(d)
                kern = sinc_kernel(d - base) * g[:, None]
                idx = base.astype(np.int64)[:, None] + offsets[None, :]
                ok = (idx >= 0) & (idx < taps)
                np.add.at(h[a, b], idx[ok], kern[ok])
        return h

    def _pressure(self, drive: np.ndarray, ideal: bool) -> np.ndarray:
        """Sound pressure (Pa) at the recorded microphones for ``drive`` (V), linear part
        only when ``ideal``."""
        v = drive
        if not ideal:
            v = _distort(v, self.harmonics_db)
            v = np.clip(v, -self.generator_range, self.generator_range)
        s = sps.sosfilt(self._speaker_sos, v * self.amp_gain, axis=0) * self.speaker_sensitivity
        return self._propagate.simulate(s)

    def linear_response(self, drive: object) -> np.ndarray:
        """The noise-free, distortion-free, perfectly timed response to ``drive``.

        The ground truth an identified model approximates: generator, amplifier, speaker,
        propagation, microphone and conditioner, nothing else.

        Parameters
        ----------
        drive : array_like, shape (samples, n_inputs)
            Volts at the generator.

        Returns
        -------
        ndarray, shape (samples, n_outputs)
            Volts at the ADC.
        """
        u = checked_drive(drive, self.n_inputs)
        p = self._pressure(u, ideal=True)
        return sps.sosfilt(self._mic_sos, p * self.volts_per_pascal, axis=0)

    def impulse_response(self, taps: int) -> np.ndarray:
        """The :meth:`linear_response` to a unit sample on each speaker.

        Parameters
        ----------
        taps : int
            Length of each impulse response.

        Returns
        -------
        ndarray, shape (n_outputs, n_inputs, taps)
            ADC volts per generator volt: the ideal FIR model of the room.
        """
        h = np.empty((self.n_outputs, self.n_inputs, int(taps)))
        for b in range(self.n_inputs):
            u = np.zeros((int(taps), self.n_inputs))
            u[0, b] = 1.0
            h[:, b, :] = self.linear_response(u).T
        return h

    def run(self, drive: object) -> np.ndarray:
        """Play ``drive`` and record the microphones.

        Parameters
        ----------
        drive : array_like, shape (samples, n_inputs)
            Volts at the waveform generator.

        Returns
        -------
        ndarray, shape (samples, n_outputs)
            Volts at the ADC, as many samples as the drive. The acquisition's latency (s) is
            kept in ``last_latency``.

        Raises
        ------
        DriveLimitError
            The drive exceeds ``limits``; nothing was played.
        """
        u = checked_drive(drive, self.n_inputs, self.limits, self.fs)
        k = u.shape[0]
        latency = self._rng.uniform(0.0, self.max_latency) * self.fs
        self.last_latency = latency / self.fs
        # The room keeps ringing after the generator stops: simulate past the drive's end.
        extra = (
            self.free_field.shape[2] + int(np.ceil(latency + abs(self.drift) * k)) + 2 * HALF_TAPS
        )
        padded = np.vstack([u, np.zeros((extra, self.n_inputs))])
        p = self._pressure(padded, ideal=False)
        if self.noise_spl is not None:
            p += self._rng.standard_normal(p.shape) * (P_REF * 10 ** (self.noise_spl / 20))
        v = sps.sosfilt(self._mic_sos, p * self.volts_per_pascal, axis=0)
        positions = np.arange(k) * (1.0 + self.drift) - latency
        y = resample(v, positions)
        np.clip(y, -self.adc_range, self.adc_range, out=y)
        if self.adc_bits is not None:
            lsb = 2 * self.adc_range / 2**self.adc_bits
            y = np.round(y / lsb) * lsb
        return y


def _selection(given: Sequence[int] | None, n: int, name: str) -> tuple[int, ...]:
    if given is None:
        return tuple(range(n))
    if isinstance(given, (str, bytes)) or not isinstance(given, Sequence):
        raise ParameterError(f"{name} must be a sequence of indices in 0..{n - 1}, got {given!r}")
    chosen = tuple(int(i) for i in given)
    if not chosen:
        raise ParameterError(f"{name} selects nothing")
    if len(set(chosen)) != len(chosen) or any(not 0 <= i < n for i in chosen):
        raise ParameterError(f"{name} must be distinct indices in 0..{n - 1}, got {list(given)}")
    return chosen


def _biquad(kind: str, f0: float, q: float, fs: float) -> np.ndarray:
    """RBJ-cookbook 2nd-order section (bilinear transform with frequency prewarping)."""
    q = positive_float(q, f"{kind} Q")
    w0 = 2 * np.pi * f0 / fs
    alpha = np.sin(w0) / (2 * q)
    c = np.cos(w0)
    if kind == "lowpass":
        b = np.array([(1 - c) / 2, 1 - c, (1 - c) / 2])
    else:
        b = np.array([(1 + c) / 2, -(1 + c), (1 + c) / 2])
    a = np.array([1 + alpha, -2 * c, 1 - alpha])
    return np.concatenate([b / a[0], a / a[0]])[None, :]


def _distort(v: np.ndarray, harmonics_db: float) -> np.ndarray:
    """Static polynomial whose 2nd and 3rd harmonics of a 1 V sine sit at ``harmonics_db``.

    For ``v = A sin ωt``: ``c2 v²`` puts ``c2 A² / 2`` at 2ω and ``c3 v³`` puts ``c3 A³ / 4``
    at 3ω, so ``c2 = 2 h`` and ``c3 = 4 h`` with ``h = 10^(harmonics_db / 20)``.
    """
    h = 10 ** (harmonics_db / 20)
    return v + 2 * h * v**2 + 4 * h * v**3
