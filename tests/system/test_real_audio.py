"""SoundDeviceRig against a real PulseAudio server (tests/audio_server.py): a null sink looped
to its monitor, reached through PortAudio's ALSA plugin, as a desk's sound card is."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.signal
from audio_server import RATE

import dfid
from dfid import ParameterError, acoustic, methods, signals
from dfid.daq import SoundDeviceRig


class _Logged(SoundDeviceRig):
    """Keeps every run's re-acquisitions."""

    def run(self, drive):
        y = super().run(drive)
        self.log.append(self.last_retries)
        return y


def _rig(channels: int) -> _Logged:
    """Every microphone is its speaker's loopback (the sink's monitor), and each is checked
    as one: on a busy machine the server drops frames without a flag, and identify_paths
    plays one speaker at a time. Six re-acquisitions: with six busy processes beside it, 10
    of 40 two-second acquisitions came back broken (silent, underflowed or with frames
    dropped), and CI's own load once broke four in a row."""
    chans = tuple(range(1, channels + 1))
    pairs = [(c, c) for c in chans]
    rig = _Logged(RATE, speakers=chans, mics=chans, device="pulse", loopback=pairs, retries=6)
    rig.log = []
    return rig


def test_a_drive_comes_back_whole_through_the_server(pulse_server):
    rig = _rig(1)
    x = signals.white_pink_noise(1.0, RATE, f1=100.0, f2=4000.0, rms=0.1, seed=3)
    x = signals.taper(x, RATE, 0.05)
    lags = []
    for _ in range(3):
        y = rig.run(x)
        assert y.shape == x.shape and y.dtype == np.float64 and np.isfinite(y).all()
        c = scipy.signal.correlate(y[:, 0], x[:, 0], mode="full", method="fft")
        lag = int(np.argmax(c)) - (len(x) - 1)
        assert 0 <= lag < RATE // 5  # the server's latency: tens of milliseconds
        # The null sink loops exactly (float32): what was played is what came back.
        np.testing.assert_allclose(y[lag:, 0], x[: len(x) - lag, 0], atol=1e-6)
        lags.append(lag)
    print(f"latency {np.array(lags) / RATE * 1e3} ms, retries {rig.log}")


@pytest.mark.slow
@pytest.mark.audio
def test_identify_and_replicate_a_band_noise_target_through_the_server(pulse_server):
    """identify_paths, then Newton ILC at its defaults with every measurement aligned to the
    model (measured_in_the_loop): the latency changes from one acquisition to the next.
    Two speakers and two microphones (the one-channel case is the same code; it took
    another 40 s of CI)."""
    channels = 2
    rig = _rig(channels)
    paths = acoustic.identify_paths(rig, taps=2048, seconds=2.0, f0=100.0, f1=4000.0, gap=0.3)
    assert np.abs(paths.drive).max() == pytest.approx(0.81, rel=1e-3)  # fitted to ±0.9
    rng = np.random.default_rng(1)
    sos = scipy.signal.butter(4, [200.0, 3000.0], "bandpass", fs=RATE, output="sos")
    x = scipy.signal.sosfiltfilt(sos, rng.standard_normal((2 * RATE, channels)), axis=0)
    target = rig.run(signals.taper(0.2 * x / np.abs(x).max(), RATE, 0.05))
    result = acoustic.measured_in_the_loop(
        rig,
        paths.model,
        target,
        methods.build("newton", paths.model),
        6,
        band=(200.0, 3000.0),
        max_lag=0.1,
    )
    spectral = result.spectral_nee_db
    print(
        f"{channels} channels: spectral NEE per run {np.round(spectral.max(axis=1), 1)} dB, "
        f"re-acquisitions per acquisition {rig.log}"
    )
    # Measured here: -38 to -154 dB after one to three updates, depending on how well each
    # acquisition aligns to the model (the loaded CI machine gave the -38). Under CI's load
    # the first update once reached -28.3 dB and the next two were rejected (ALSA underruns,
    # no acquisition flagged), so five updates are asked for; each run is 4 s of the server's.
    assert spectral[1:].max(axis=1).min() <= -30.0


@pytest.fixture
def busy():
    """Both cores kept busy beside the test, as a lab PC running other work is."""
    import subprocess
    import sys

    spin = [
        subprocess.Popen(
            [
                sys.executable,
                "-c",
                "import time\nt = time.time()\nwhile time.time() - t < 300: pass",
            ]
        )
        for _ in range(2)
    ]
    yield
    for p in spin:
        p.kill()
        p.wait()


def aligned_correlation(y: np.ndarray, x: np.ndarray, fs: float) -> float:
    """The correlation coefficient of ``y`` with ``x`` over their overlap at the lag
    dfid.align finds: 1 when every sample is the drive's, late by the latency. (Not the
    peak of the raw cross-correlation, which for a tone lies whole periods off the latency
    and scored exact records 0.989-0.998.)"""
    lag = int(round(dfid.align(y, x, fs=fs, max_lag=0.2, fractional=False).lag))
    a, b = y[max(lag, 0) :, 0], x[: len(x) - max(lag, 0), 0]
    return float(a @ b / np.sqrt((a @ a) * (b @ b)))


@pytest.mark.slow
@pytest.mark.audio
@pytest.mark.parametrize(
    "sink,rate",
    [(48_000, 48_000.0), (44_100, 44_100.0), (None, 12_000.0)],
    ids=["48k", "44.1k", "12k-on-a-16k-sink"],
)
def test_no_silent_bad_record_on_a_busy_machine(pulse_server, busy, sink, rate):
    """At the server's usual rates and at one it must resample, with both cores busy:
    every acquisition through the gate is what was played (aligned correlation ≥ 0.999)
    or refused with DaqError; none comes back as silence or garbage, and a rate the server
    would resample is refused when the rig is made.

    Measured here (``benches/python/audio_loopback.py --count 16``, both cores busy): 32 of
    32 at 1.0000000 at 48 and 44.1 kHz, some after a re-acquisition."""
    import audio_server

    from dfid import DaqError
    from dfid.gate import DEFAULT_GATE

    audio_server.use(sink, pulse_server)
    try:
        if sink is None:  # the server resamples 12 kHz onto its 16 kHz sink: refused
            with pytest.raises(ParameterError, match="plays at 16000 Hz: fs=12000"):
                SoundDeviceRig(rate, device="pulse")
            return
        rig = SoundDeviceRig(rate, device="pulse", retries=3)
        x = signals.taper(
            0.3 * np.sin(2 * np.pi * 440.0 * np.arange(int(rate) // 2) / rate)[:, None], rate, 0.05
        )
        outcomes = []
        for _ in range(6):
            try:
                y, _ = DEFAULT_GATE.acquire(rig, x)
            except DaqError as exc:
                outcomes.append(f"refused: {exc}")
                continue
            outcomes.append(round(aligned_correlation(y, x, rate), 7))
        print(f"{rate:g} Hz on the {sink or audio_server.RATE} Hz sink: {outcomes}")
        assert all(isinstance(o, str) or o >= 0.999 for o in outcomes), outcomes
        assert sum(not isinstance(o, str) for o in outcomes) >= 3  # the card mostly works
    finally:
        audio_server.use(None, pulse_server)


@pytest.mark.slow
@pytest.mark.audio
@pytest.mark.parametrize("rate", [48_000, 44_100], ids=["48k", "44.1k"])
def test_with_a_loopback_every_record_on_a_busy_machine_is_the_drive_exactly(
    pulse_server, busy, rate
):
    """Band noise through the server at its usual rates with both cores busy: the sink's
    monitor is the speaker's loopback, so every record that comes back is the drive late by
    the latency, sample for sample (frames the server dropped unflagged are re-acquired), or
    the run is refused. Without the loopback, 2-6 of 60 one-second records beside eight busy
    processes had frames missing (the 16 kHz sink; ``dfid.daq.loopback``)."""
    import audio_server

    from dfid import DaqError

    audio_server.use(rate, pulse_server)
    try:
        rig = SoundDeviceRig(rate, device="pulse", loopback=(1, 1), retries=4)
        x = signals.white_pink_noise(1.0, rate, f1=100.0, f2=4000.0, rms=0.1, seed=5)
        x = signals.taper(x, rate, 0.05)
        outcomes = []
        for _ in range(6):
            try:
                y = rig.run(x)
            except DaqError as exc:
                outcomes.append(f"refused: {exc}")
                continue
            lag = int(round(dfid.align(y, x, fs=rate, max_lag=0.2, fractional=False).lag))
            outcomes.append(float(np.abs(y[lag:, 0] - x[: len(x) - lag, 0]).max()))
        print(f"{rate} Hz, busy: {outcomes}")
        assert all(isinstance(o, str) or o <= 1e-6 for o in outcomes), outcomes
        assert sum(not isinstance(o, str) for o in outcomes) >= 3  # the card mostly works
    finally:
        audio_server.use(None, pulse_server)
