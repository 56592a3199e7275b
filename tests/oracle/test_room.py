"""The simulated acoustic room against the physics it claims: delays, spreading, directivity,
the speaker's response, distortion, noise, quantisation, and the DAQ's timing faults."""

import numpy as np
import pytest
from scipy import signal as sps

import dfid
from dfid.daq import LAYOUTS, AcousticRoom, Layout
from dfid.daq.room import P_REF

FS = 12_000.0


def line_layout(distances, axes=None):
    """One speaker at the origin side of the chamber, microphones on its axis."""
    spk = np.array([[0.5, 1.2, 1.2]])
    mics = np.array([[0.5 + r, 1.2, 1.2] for r in distances])
    if axes is None:
        axes = [[-1.0, 0.0, 0.0]] * len(distances)
    return Layout(speakers=spk, mics=mics, mic_axes=np.array(axes, float))


def quiet(layout, **kw):
    opts = dict(noise_spl=None, adc_bits=None, max_latency=0.0, drift_ppm=0.0, seed=0)
    opts.update(kw)
    return AcousticRoom(layout, **opts)


def test_free_field_is_a_fractional_delay_with_spherical_spreading():
    room = quiet(line_layout([0.7, 1.4]), directivity=0.0)
    n = 4096
    f = np.fft.rfftfreq(n, 1 / FS)
    band = f < 0.4 * FS
    for j, r in enumerate((0.7, 1.4)):
        tau = r / room.speed_of_sound
        H = np.fft.rfft(room.free_field[j, 0], n)
        expected = np.exp(-2j * np.pi * f * tau) / r
        assert np.max(np.abs(H[band] - expected[band])) < 2e-3 / r
    assert room.free_field[0, 0].sum() / room.free_field[1, 0].sum() == pytest.approx(2, rel=1e-9)


def test_microphone_directivity_follows_the_pattern():
    # The same distance, mics turned 0, 90 and 180 degrees away from the speaker.
    spk = np.array([[1.5, 1.2, 1.2]])
    mics = np.array([[2.5, 1.2, 1.2], [1.5, 2.2, 1.2], [0.5, 1.2, 1.2]])
    axes = np.array([[-1.0, 0, 0], [1.0, 0, 0], [-1.0, 0, 0]])
    a = 0.3
    room = quiet(Layout(spk, mics, axes), directivity=a)
    gains = np.abs(np.fft.rfft(room.free_field[:, 0], 4096)[:, 20])
    assert gains / gains[0] == pytest.approx([1.0, 1 - a, 1 - 2 * a], rel=1e-3)


def test_speaker_response_matches_its_sections():
    room = quiet("unshifted", speakers=[0], mics=[0])
    h = room.impulse_response(8192)[0, 0]
    f = np.array([32.0, 100.0, 300.0, 1000.0, 2200.0, 4000.0])
    H = np.abs(np.exp(-2j * np.pi * np.outer(f, np.arange(h.size)) / FS) @ h)
    sos = np.vstack([room._speaker_sos, room._mic_sos])
    _, ref = sps.sosfreqz(sos, worN=f, fs=FS)
    gain = room.amp_gain * room.speaker_sensitivity * room.volts_per_pascal
    direct = np.abs(np.fft.rfft(room.free_field[0, 0], 8192))
    flat = gain * direct[int(300 / FS * 8192)]
    assert H / flat == pytest.approx(np.abs(ref), rel=0.02)
    # The box alone: |H| = Q = 0.7 at resonance; the chain: flat from 300 Hz to 1 kHz and
    # falling above 2 kHz.
    _, box = sps.sosfreqz(room._speaker_sos, worN=[32.0], fs=FS)
    assert abs(box[0]) == pytest.approx(0.7, rel=0.01)
    assert abs(20 * np.log10(H[2] / H[3])) < 1.0
    assert H[-1] < 0.5 * flat


def test_generator_harmonics_sit_45_db_down():
    room = quiet("unshifted", speakers=[0], mics=[0], harmonics_db=-45.0)
    t = np.arange(18_000) / FS
    u = np.sin(2 * np.pi * 200 * t)[:, None]
    window = np.hanning(6000)
    # 0.5 s analysed: 2 Hz lines, the tone and its harmonics on whole bins.
    spec = np.abs(np.fft.rfft(room.run(u)[6000:12_000, 0] * window))
    lin = np.abs(np.fft.rfft(room.linear_response(u)[6000:12_000, 0] * window))
    levels = 20 * np.log10(spec[[100, 200, 300]] / spec[100])
    # The chain is within 0.2 dB from 200 to 600 Hz, so the harmonics arrive as generated.
    assert levels[1:] == pytest.approx([-45.0, -45.0], abs=0.5)
    assert lin[200] < 1e-5 * lin[100]


def test_a_drive_over_the_soft_limit_is_refused_before_play():
    room = AcousticRoom(seed=1)
    u = np.zeros((1000, 2))
    u[10, 1] = 3.6
    with pytest.raises(dfid.DriveLimitError, match="not played"):
        room.run(u)
    assert room.last_latency is None
    with pytest.raises(dfid.ParameterError, match="range"):
        AcousticRoom(soft_limit=6.0)


def test_noise_floor_matches_the_chamber():
    room = AcousticRoom("unshifted", seed=3, adc_bits=None, max_latency=0.0)
    y = room.run(np.zeros((120_000, 2)))
    impulse = np.zeros(20_000)
    impulse[0] = 1.0
    band_gain = np.sqrt(np.sum(sps.sosfilt(room._mic_sos, impulse) ** 2))
    expected = P_REF * 10 ** (15.5 / 20) * room.volts_per_pascal * band_gain
    assert np.sqrt(np.mean(y[2000:] ** 2, axis=0)) == pytest.approx([expected] * 2, rel=0.03)


def test_adc_quantises_and_clips():
    room = AcousticRoom(seed=4, adc_bits=8, adc_range=0.2)
    t = np.arange(12_000) / FS
    y = room.run(np.column_stack([np.sin(2 * np.pi * 300 * t)] * 2))
    lsb = 0.4 / 2**8
    assert np.allclose(y / lsb, np.round(y / lsb), atol=1e-9)
    assert np.abs(y).max() == pytest.approx(0.2, abs=lsb)


def test_each_acquisition_has_its_own_latency_which_alignment_removes():
    room = AcousticRoom(seed=5, noise_spl=None, adc_bits=None, drift_ppm=0.0, max_latency=0.005)
    rng = np.random.default_rng(0)
    u = sps.sosfilt(sps.butter(4, 3000, fs=FS, output="sos"), rng.standard_normal((24_000, 2)))
    u = 0.5 * u / u.std()
    y1 = room.run(u)
    l1 = room.last_latency
    y2 = room.run(u)
    l2 = room.last_latency
    assert 0 <= l1 <= 0.005 and 0 <= l2 <= 0.005 and l1 != l2
    a = dfid.align(y2, y1, fs=FS)
    assert a.seconds == pytest.approx(l2 - l1, abs=0.02 / FS)
    inner = slice(200, -200)
    assert dfid.metrics.nee_db(a.aligned[inner] - y1[inner], y1[inner]).max() < -40


def test_clock_drift_stretches_the_record():
    room = AcousticRoom(seed=6, noise_spl=None, adc_bits=None, max_latency=0.0, drift_ppm=200)
    assert 0 < abs(room.drift) <= 200e-6
    t = np.arange(120_000) / FS
    u = np.column_stack([np.sin(2 * np.pi * 1000 * t)] * 2) * 0.5
    y = room.run(u)[:, 0]
    # The recorded tone is at 1 kHz · (1 + drift): the clock that samples it runs at fs·(1+d)
    # in generator time, so each recorded sample advances 1 + d generator samples.
    spec = np.abs(np.fft.rfft(y[12_000:] * np.hanning(108_000), 1 << 22))
    peak = np.argmax(spec) * FS / (1 << 22)
    assert peak == pytest.approx(1000 * (1 + room.drift), abs=0.01)


def test_reflections_add_the_image_sources():
    lay = line_layout([1.0])
    anechoic = quiet(lay, directivity=0.0)
    room = quiet(lay, directivity=0.0, reflection=0.2, reflection_order=1)
    extra = room.free_field[0, 0, : anechoic.free_field.shape[2]] - anechoic.free_field[0, 0]
    # Floor bounce: the image is mirrored in z = 0, at distance sqrt(1 + (2·1.2)²).
    r = np.hypot(1.0, 2 * 1.2)
    k = int(round(r / room.speed_of_sound * FS))
    window = room.free_field[0, 0, k - 3 : k + 4]
    assert window.max() > 0.5 * 0.2 / r
    assert np.abs(extra[: int(1.0 / room.speed_of_sound * FS) + 20]).max() < 1e-12
    assert room.free_field.shape[2] > anechoic.free_field.shape[2]


def test_runs_are_reproducible_from_the_seed():
    u = np.random.default_rng(1).standard_normal((5000, 2)) * 0.2
    a, b = AcousticRoom(seed=9), AcousticRoom(seed=9)
    assert np.array_equal(a.run(u), b.run(u))
    assert not np.array_equal(a.run(u), AcousticRoom(seed=10).run(u))


def test_layouts_and_selection():
    shifted = AcousticRoom("shifted", seed=0)
    unshifted = AcousticRoom("unshifted", seed=0)
    d_s, d_u = LAYOUTS["shifted"].distances(), LAYOUTS["unshifted"].distances()
    assert d_s[0, 0] < d_u[0, 0] and d_s[1, 1] > d_u[1, 1]  # Fig 7.6: mic 1 in, mic 2 out
    assert not np.allclose(shifted.free_field[:, :, :40], unshifted.free_field[:, :, :40])
    simo = AcousticRoom(speakers=[0], mics=[0, 1])
    assert (simo.n_inputs, simo.n_outputs) == (1, 2)
    assert simo.output_units == ("V", "V")
    with pytest.raises(dfid.ParameterError, match="speakers"):
        AcousticRoom(speakers=[0, 0])
    with pytest.raises(dfid.ParameterError, match="layout"):
        AcousticRoom("diagonal")
    with pytest.raises(dfid.ParameterError, match="outside"):
        Layout(np.array([[0.5, 0.5, 9.0]]), np.array([[1.0, 1.0, 1.0]]), np.array([[1, 0, 0]]))
    with pytest.raises(dfid.ShapeError, match="mic_axes"):
        Layout(np.array([[0.5, 0.5, 1.0]]), np.array([[1.0, 1.0, 1.0]]), np.ones((2, 3)))


def test_image_sources_match_pyroomacoustics():
    pra = pytest.importorskip("pyroomacoustics")
    from dfid.daq.layout import image_sources

    lay = LAYOUTS["unshifted"]
    ours = image_sources(lay, 0.8, 2)
    for s, (pos, amp) in enumerate(ours):
        room = pra.ShoeBox(
            list(lay.chamber), fs=FS, materials=pra.Material(1 - 0.8**2), max_order=2
        )
        room.add_source(lay.speakers[s])
        room.add_microphone(lay.mics[0])
        room.image_source_model()
        src = room.sources[0]
        theirs = np.column_stack([src.images.T, src.damping[0]])
        mine = np.column_stack([pos, amp])
        order = np.lexsort(mine.T[::-1])
        ref = np.lexsort(theirs.T[::-1])
        assert mine.shape == theirs.shape
        assert np.allclose(mine[order], theirs[ref], atol=1e-12)
