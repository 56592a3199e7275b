"""Real DAQ backends against fakes of their drivers, and the rig protocol on every rig."""

import ctypes
from types import SimpleNamespace

import numpy as np
import pytest

import dfid
from dfid import benches, signals
from dfid.daq import (
    AcousticRoom,
    AnalogDiscoveryRig,
    SoundDeviceRig,
    analog_discovery,
    sound_device,
)

# --- a fake sounddevice -------------------------------------------------------------------


class _Flags(SimpleNamespace):
    """sounddevice's CallbackFlags: attributes, and the set ones as its text."""

    def __str__(self):
        return ", ".join(k.replace("_", " ") for k, v in vars(self).items() if v)


class _Loop(np.ndarray):
    """A callback's input that reads its own output at half gain when indexed (no latency)."""

    def __new__(cls, loop, out, common):
        obj = np.asarray(loop).view(cls)
        obj.out, obj.common = out, common
        return obj

    def __getitem__(self, index):
        self.view(np.ndarray)[:, : self.common] = 0.5 * self.out[:, : self.common]
        return self.view(np.ndarray)[index]


class FakeSoundDevice:
    """A duplex ``Stream`` that loops each output back to the input of the same number, at
    half gain and no latency, calling back in blocks of 256 frames from a thread as
    PortAudio does.

    ``overflow``: True, every acquisition overflows in every callback after its start; an
    int, that many acquisitions do. Every acquisition also flags input underflow in its first
    callbacks, as ALSA's PulseAudio plugin does while the stream starts. ``hole``, likewise:
    acquisitions whose input is silent for one callback at frame ``hole_at``, unflagged, as
    PulseAudio on a busy machine leaves them.
    """

    class PortAudioError(Exception):
        pass

    class CallbackStop(Exception):  # noqa: N818 - sounddevice's name
        pass

    def __init__(self, overflow=False, fail=False, stall=False, hole=False, hole_at=36_096):
        self.calls = []
        self.overflow = overflow
        self.hole, self.hole_at = hole, hole_at
        self.fail = fail
        self.stall = stall

    def Stream(self, samplerate, device, channels, dtype, latency, callback, finished_callback):  # noqa: N802
        fake = self
        self.calls.append(("Stream", samplerate, channels, dtype, latency))
        assert dtype == "float32" and latency == "high"
        if self.fail:
            raise self.PortAudioError("Error opening stream")
        over = self.overflow
        if over is not True and over:
            self.overflow -= 1
        hole = self.hole
        if hole is not True and hole:
            self.hole -= 1
        n_in, n_out = channels
        late = 1024  # after the start-up's underflows

        class Stream:
            latency = (0.01, 0.01)

            def __enter__(self):
                import threading

                def play():
                    if fake.stall:
                        return
                    frame = 0
                    while True:
                        out = np.zeros((256, n_out), np.float32)
                        loop = np.zeros((256, n_in), np.float32)
                        common = 0 if hole and frame == fake.hole_at else min(n_in, n_out)

                        status = _Flags(
                            input_underflow=frame < 256,
                            input_overflow=bool(over) and frame >= late,
                            output_underflow=False,
                            output_overflow=False,
                        )
                        flagged = status if any(vars(status).values()) else None
                        try:
                            callback(_Loop(loop, out, common), out, 256, None, flagged)
                        except fake.CallbackStop:
                            break
                        frame += 256
                    finished_callback()

                self.thread = threading.Thread(target=play)
                self.thread.start()
                return self

            def __exit__(self, *exc):
                self.thread.join()

        return Stream()


def test_sound_device_rig_plays_and_records_in_one_stream():
    sd = FakeSoundDevice()
    rig = SoundDeviceRig(48_000, speakers=[1, 2], mics=[2], backend=sd)
    u = np.column_stack([np.linspace(-0.5, 0.5, 1000), np.linspace(0.5, -0.5, 1000)])
    y = rig.run(u)
    assert sd.calls == [("Stream", 48_000.0, (2, 2), "float32", "high")]
    assert y.dtype == np.float64 and y.shape == (1000, 1)
    # Speaker 2 loops to mic 2; the start-up's input underflow is no gap.
    np.testing.assert_allclose(y[:, 0], 0.5 * u[:, 1], atol=1e-7)
    assert rig.last_retries == 0


def _band_noise(seconds, fs=48_000, seed=0):
    x = signals.white_pink_noise(seconds, fs, f1=100.0, f2=4000.0, rms=0.1, seed=seed)
    return signals.taper(x, fs, 0.05)


def test_a_loopback_catches_a_stretch_of_silence_no_flag_told():
    u = _band_noise(0.5)
    # Unflagged, the hole reaches the record: only a loopback can tell.
    blind = SoundDeviceRig(48_000, backend=FakeSoundDevice(hole=1))
    y = blind.run(u)
    assert blind.last_retries == 0 and not np.any(y[12_096:12_352])
    rig = SoundDeviceRig(48_000, backend=FakeSoundDevice(hole=1), loopback=(1, 1))
    np.testing.assert_allclose(rig.run(u), 0.5 * u, atol=1e-7)
    assert rig.last_retries == 1
    # Every acquisition holed: refused, saying why.
    stuck = SoundDeviceRig(48_000, backend=FakeSoundDevice(hole=True), loopback=(1, 1), retries=1)
    with pytest.raises(dfid.DaqError, match="loopback did not follow the drive in 1 of"):
        stuck.run(u)


def test_a_loopback_per_speaker_catches_a_hole_while_only_the_second_plays():
    """One speaker at a time, as identify_paths plays: the first speaker's loopback is quiet
    while the second plays, so only the second's can see a hole there."""
    half = _band_noise(0.25)
    u = np.zeros((2 * half.shape[0], 2))
    u[: half.shape[0], 0], u[half.shape[0] :, 1] = half[:, 0], half[:, 0]
    hole = 164 * 256  # a callback past the preroll (24,000) that carries only speaker 2
    first = SoundDeviceRig(
        48_000,
        speakers=[1, 2],
        mics=[1, 2],
        loopback=(1, 1),
        backend=FakeSoundDevice(hole=1, hole_at=hole),
    )
    first.run(u)
    assert first.last_retries == 0  # unseen
    both = SoundDeviceRig(
        48_000,
        speakers=[1, 2],
        mics=[1, 2],
        loopback=[(1, 1), (2, 2)],
        backend=FakeSoundDevice(hole=1, hole_at=hole),
    )
    np.testing.assert_allclose(both.run(u), 0.5 * u, atol=1e-7)
    assert both.last_retries == 1 and both.loopback == ((1, 1), (2, 2))


def test_a_loopback_input_besides_the_mics_is_recorded_and_not_returned():
    sd = FakeSoundDevice()
    rig = SoundDeviceRig(48_000, speakers=[1, 2], mics=[2], loopback=(1, 1), backend=sd)
    u = np.column_stack([_band_noise(0.5, seed=1), _band_noise(0.5, seed=2)])
    y = rig.run(u)
    assert sd.calls[0][2] == (2, 2) and y.shape == (u.shape[0], 1)
    np.testing.assert_allclose(y[:, 0], 0.5 * u[:, 1], atol=1e-7)
    for wrong in ((3, 1), (1, 0), (1,), "1,1", (1.0, 1), (True, 1), [], [(1, 1), (3, 3)], 5):
        with pytest.raises(dfid.ParameterError, match="loopback must be"):
            SoundDeviceRig(48_000, speakers=[1, 2], loopback=wrong, backend=sd)


def test_sound_device_faults_become_daq_errors():
    with pytest.raises(dfid.DaqError, match="dropped"):
        SoundDeviceRig(backend=FakeSoundDevice(overflow=True)).run(np.zeros((5000, 1)))
    with pytest.raises(dfid.DaqError, match="failed"):
        SoundDeviceRig(backend=FakeSoundDevice(fail=True)).run(np.zeros((100, 1)))
    with pytest.raises(dfid.DaqError, match="delivered 0 of 24100 frames"):
        SoundDeviceRig(backend=FakeSoundDevice(stall=True), timeout=0.1).run(np.zeros((100, 1)))
    with pytest.raises(dfid.ParameterError, match="channel numbers"):
        SoundDeviceRig(speakers=[0], backend=FakeSoundDevice())


def test_missing_drivers_say_what_to_install(monkeypatch):
    import importlib

    def refuse(name):
        raise OSError("PortAudio library not found")

    monkeypatch.setattr(importlib, "import_module", refuse)
    assert sound_device.available() is False
    assert analog_discovery.available() is False
    with pytest.raises(dfid.DaqError, match="PortAudio"):
        SoundDeviceRig()
    with pytest.raises(dfid.DaqError, match="WaveForms"):
        AnalogDiscoveryRig()


# --- a fake dwfpy ------------------------------------------------------------------------


class FakeDwf:
    """An Analog Discovery 2 whose scope channel c records generator channel c (loopback)."""

    class WaveformsError(Exception):
        pass

    TriggerSource = SimpleNamespace(ANALOG_IN=4)

    def __init__(self, lose=0, buffer=1000, fail=False):
        self.log = []
        self.lose = lose
        self.buffer = buffer
        self.fail = fail
        self.opened = 0

    def AnalogDiscovery2(self, serial_number=None):  # noqa: N802 - the driver's class name
        fake = self
        if fake.fail:
            raise fake.WaveformsError("Device not found")
        fake.opened += 1

        class Node:
            def __init__(self, ch):
                self.ch, self.samples = ch, []

            def set_data_samples(self, samples):
                fake.log.append(("prefill", self.ch, len(samples)))
                self.samples.extend(samples)

            def set_play_samples(self, samples):
                assert isinstance(samples, ctypes.Array)
                self.samples.extend(list(samples))

            def play_status(self):
                return fake.buffer, fake.lose, 0

        class Channel:
            def __init__(self, ch):
                self.ch, self.node = ch, Node(ch)
                self.trigger = SimpleNamespace(source=None)

            def setup(self, function, frequency, amplitude):
                fake.log.append(("setup", self.ch, function, frequency, amplitude))
                self.amplitude = amplitude

            def __getitem__(self, i):
                assert i == 0
                return self.node

            def configure(self, start):
                fake.log.append(("start awg", self.ch, self.trigger.source))

        channels = [Channel(0), Channel(1)]

        class Recorder:
            def __init__(self, samples):
                self.samples = samples
                self.lost_samples = self.corrupted_samples = 0
                self.channels = [SimpleNamespace(data_samples=None) for _ in range(2)]

            def record(self, callback):
                fake.log.append(("record",))
                for _ in range(10 * self.samples // fake.buffer + 10):
                    callback(self)
                for c in channels:
                    played = np.array(c.node.samples[: self.samples]) * getattr(c, "amplitude", 0)
                    self.channels[c.ch].data_samples = np.pad(
                        played, (0, self.samples - len(played))
                    )

        class AnalogInput:
            def setup_channel(self, ch, range):
                fake.log.append(("scope", ch, range))

            def record(self, sample_rate, length, configure):
                fake.log.append(("record setup", sample_rate, round(length * sample_rate)))
                return Recorder(round(length * sample_rate))

        class Device:
            analog_input = AnalogInput()
            analog_output = channels

            def __enter__(self):
                return self

            def __exit__(self, *exc):
                fake.log.append(("close",))

        return Device()


def test_analog_discovery_streams_the_drive_and_records_it():
    dwf = FakeDwf()
    rig = AnalogDiscoveryRig(12_000, awg=[0, 1], scope=[1, 0], backend=dwf)
    t = np.arange(10_000) / 12_000
    u = np.column_stack([3 * np.sin(2 * np.pi * 50 * t), np.cos(2 * np.pi * 80 * t)])
    y = rig.run(u)
    assert y.shape == (10_000, 2) and y.dtype == np.float64
    assert np.allclose(y, u[:, ::-1], atol=1e-12)  # scope 1 sees W2, scope 0 sees W1
    kinds = [entry[0] for entry in dwf.log]
    assert kinds.index("setup") < kinds.index("start awg") < kinds.index("record")
    assert ("start awg", 0, FakeDwf.TriggerSource.ANALOG_IN) in dwf.log  # one start for both
    assert ("record setup", 12_000.0, 10_000) in dwf.log
    assert kinds[-1] == "close"


def test_analog_discovery_faults_become_daq_errors():
    with pytest.raises(dfid.DaqError, match="lost"):
        AnalogDiscoveryRig(backend=FakeDwf(lose=3)).run(np.zeros((5000, 1)))
    with pytest.raises(dfid.DaqError, match="Device not found"):
        AnalogDiscoveryRig(backend=FakeDwf(fail=True)).run(np.zeros((100, 1)))
    with pytest.raises(dfid.DriveLimitError, match="full scale"):
        AnalogDiscoveryRig(
            amplitude=1.0, limits=dfid.DriveLimits(min=-3, max=3), backend=FakeDwf()
        ).run(np.full((100, 1), 2.0))


# --- the rig protocol, on every rig --------------------------------------------------------


def _rigs():
    model = dfid.FirModel(np.random.default_rng(0).standard_normal((2, 1, 8)), 1000.0)
    return {
        "acoustic room": lambda: (AcousticRoom(seed=0), None),
        "simulated bench": lambda: (benches.linear(), None),
        "model": lambda: (dfid.ModelRig(model, limits=dfid.DriveLimits(min=-1, max=1)), None),
        "sound card": lambda: (lambda sd: (SoundDeviceRig(backend=sd), sd))(FakeSoundDevice()),
        "analog discovery": lambda: (lambda d: (AnalogDiscoveryRig(backend=d), d))(FakeDwf()),
    }


def _touched(rig, device):
    if isinstance(rig, AcousticRoom):
        return rig.last_latency is not None
    if isinstance(device, FakeSoundDevice):
        return bool(device.calls)
    if isinstance(device, FakeDwf):
        return device.opened > 0
    return None


@pytest.mark.parametrize("name", list(_rigs()))
def test_rig_protocol(name):
    rig, device = _rigs()[name]()
    assert isinstance(rig, dfid.Rig)
    for attr in ("input_names", "input_units"):
        assert len(getattr(rig, attr)) == rig.n_inputs
    for attr in ("output_names", "output_units"):
        assert len(getattr(rig, attr)) == rig.n_outputs
    limits = getattr(rig, "limits", None)
    if limits is not None:
        over = np.zeros((2000, rig.n_inputs))
        over[100, -1] = 1e3
        with pytest.raises(dfid.DriveLimitError):
            rig.run(over)
        assert not _touched(rig, device)  # refused before anything reached the hardware
    with pytest.raises(dfid.ShapeError, match="channel"):
        rig.run(np.zeros((2000, rig.n_inputs + 1)))
    bad = np.zeros((2000, rig.n_inputs))
    bad[5, 0] = np.nan
    with pytest.raises(dfid.NonFiniteError):
        rig.run(bad)
    drive = np.zeros((2000, rig.n_inputs), dtype=np.float32)
    drive[:200, 0] = 0.1
    y = rig.run(drive)
    assert isinstance(y, np.ndarray) and y.dtype == np.float64
    assert y.shape == (2000, rig.n_outputs)
    assert np.isfinite(y).all()


def test_identify_paths_fits_its_chirp_to_a_sound_cards_limits():
    from dfid import acoustic

    sd = FakeSoundDevice()
    rig = SoundDeviceRig(12_000, speakers=[1], mics=[1], backend=sd)  # ±0.9 full scale
    paths = acoustic.identify_paths(rig, seconds=1.0, taps=64, gap=0.1)
    assert np.abs(paths.drive).max() == pytest.approx(0.81, rel=1e-3)
    assert paths.model.taps[0, 0, 0] == pytest.approx(0.5, abs=0.05)  # the fake's half gain
    limits = dfid.DriveLimits(max=2.0, min=-1.0, max_rate=2 * np.pi * 100.0)
    np.testing.assert_allclose(limits.sine_amplitude(1, 200.0), [0.45])  # the rate binds
    with pytest.raises(dfid.DriveLimitError):
        acoustic.identify_paths(rig, seconds=1.0, taps=64, gap=0.1, amplitude=1.0)


def test_an_overflowed_acquisition_is_retried_then_refused():
    sd = FakeSoundDevice(overflow=2)
    rig = SoundDeviceRig(48_000, speakers=[1], mics=[1], backend=sd)
    u = np.linspace(-0.5, 0.5, 5000)[:, None]
    y = rig.run(u)
    assert rig.last_retries == 2 and [c[0] for c in sd.calls].count("Stream") == 3
    np.testing.assert_allclose(y[:, 0], 0.5 * u[:, 0], atol=1e-7)
    stuck = SoundDeviceRig(48_000, backend=FakeSoundDevice(overflow=True), retries=1)
    with pytest.raises(dfid.DaqError, match="all 2 acquisitions.*input overflow at frame 0"):
        stuck.run(u)
    with pytest.raises(dfid.ParameterError, match="retries"):
        SoundDeviceRig(backend=sd, retries=-1)


def test_a_sessions_run_records_the_acquisitions_it_retried(tmp_path):
    from dfid import campaign, io

    sd = FakeSoundDevice(overflow=1)  # the first acquisition overflows once
    rig = SoundDeviceRig(1000, speakers=[1], mics=[1], backend=sd)
    model = dfid.FirModel(np.full((1, 1, 1), 0.5), 1000.0)
    target = 0.2 * np.sin(np.linspace(0, 20, 2000))[:, None]
    s = campaign.Session.create(
        tmp_path / "s", rig=rig, target=io.TimeHistory(target, 1000.0), model=model
    )
    campaign.run(s, rig, dfid.NewtonILC(model), iterations=3)
    assert [r["retries"] for r in campaign.Session.open(tmp_path / "s").runs] == [1, 0, 0]
