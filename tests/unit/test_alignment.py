"""Alignment by cross-correlation, and the phase-blind spectral NEE that needs none."""

import numpy as np
import pytest
from scipy import signal as sps

import dfid
from dfid.alignment import shift
from dfid.metrics import spectral_nee, spectral_nee_db

FS = 12_000.0


@pytest.fixture(scope="module")
def noise():
    rng = np.random.default_rng(7)
    x = rng.standard_normal((20_000, 2))
    return sps.sosfiltfilt(sps.butter(6, 4000, fs=FS, output="sos"), x, axis=0)


@pytest.mark.parametrize("lag", [0.0, 3.0, 7.3, -12.71, 250.5])
def test_a_fractional_delay_is_recovered(noise, lag):
    delayed = shift(noise, -lag)
    a = dfid.align(delayed, noise, fs=FS)
    assert a.lag == pytest.approx(lag, abs=1e-3)
    assert a.seconds == pytest.approx(lag / FS, abs=1e-3 / FS)
    assert a.correlation > 0.97 * (1 - abs(lag) / noise.shape[0])
    inner = slice(300, -300)
    err = a.aligned[inner] - noise[inner]
    assert dfid.metrics.nee_db(err, noise[inner]).max() < -60


@pytest.mark.parametrize("late", [40, -25])
def test_a_low_pass_record_from_a_late_acquisition_is_placed_at_its_delay(late):
    """A record whose correlation peak is a hundred samples wide (noise below 20 Hz at
    1 kHz), acquired late (or early): where the records overlap less on one side of the
    peak, the peak of their raw correlation leans to the other (40 samples late was
    placed at 39.997; the linear bench's response, at 39.75)."""
    rng = np.random.default_rng(3)
    x = sps.sosfiltfilt(sps.butter(4, 20.0, fs=1000.0, output="sos"), rng.standard_normal(20_000))
    x = x[:, None]
    y = np.zeros_like(x)
    if late >= 0:
        y[late:] = x[: x.shape[0] - late]
    else:
        y[:late] = x[-late:]
    a = dfid.align(y, x, fs=1000.0)
    assert a.lag == pytest.approx(late, abs=1e-6)
    r = a.recorded
    assert dfid.metrics.nee_db(a.aligned[r] - x[r], x[r]).max() < -100


def test_a_low_pass_fractional_delay_is_recovered():
    rng = np.random.default_rng(3)
    f, phase = rng.uniform(0.5, 20.0, 40), rng.uniform(0, 2 * np.pi, 40)
    t = np.arange(20_000) / 1000.0

    def tones(delay):  # 40 tones below 20 Hz, sampled ``delay`` samples late
        return np.sin(2 * np.pi * f * (t[:, None] - delay / 1000.0) + phase).sum(axis=1)[:, None]

    for lag in (12.3, -7.6):
        assert dfid.align(tones(lag), tones(0.0), fs=1000.0).lag == pytest.approx(lag, abs=0.02)


@pytest.mark.parametrize("late", [0, 37, 2049, -500])
def test_a_tapered_tone_is_aligned_to_its_delay_not_whole_periods_off(late):
    """A 440 Hz tone at 48 kHz (109 samples a period), faded in and out: its raw
    cross-correlation peaks periods off where the overlap is longer (2,049 samples late
    was found at 1,613); the coefficient over the overlap is 1 at the delay alone."""
    fs, n = 48_000.0, 24_000
    x = dfid.signals.taper(0.3 * np.sin(2 * np.pi * 440.0 * np.arange(n) / fs)[:, None], fs, 0.05)
    y = np.zeros_like(x)
    if late >= 0:
        y[late:] = x[: n - late]
    else:
        y[:late] = x[-late:]
    a = dfid.align(y, x, fs=fs, max_lag=0.2)
    assert a.lag == pytest.approx(late, abs=0.05)


def test_shift_is_a_band_limited_delay(noise):
    # A whole-sample shift is exact; a fractional one undoes itself away from the ends.
    assert np.allclose(shift(noise, 5)[:-5], noise[5:], atol=1e-12)
    assert np.all(shift(noise, 5)[-5:] == 0)
    back = shift(shift(noise, 2.5), -2.5)
    assert np.allclose(back[2000:-2000], noise[2000:-2000], atol=1e-3 * noise.std())


def test_max_lag_bounds_the_search(noise):
    far = shift(noise, -400.0)
    assert dfid.align(far, noise, fs=FS, max_lag=0.05).lag == pytest.approx(400, abs=1e-3)
    assert abs(dfid.align(far, noise, fs=FS, max_lag=0.01).lag) <= 120


def test_alignment_refuses_silence_and_mismatched_records(noise):
    with pytest.raises(dfid.ParameterError, match="all zeros"):
        dfid.align(np.zeros_like(noise), noise)
    with pytest.raises(dfid.ShapeError):
        dfid.align(noise[:100], noise)
    with pytest.raises(dfid.ShapeError):
        dfid.align(noise[:, :1], noise)


def test_spectral_nee_is_blind_to_delay_but_not_to_gain(noise):
    delayed = shift(noise, -40.0)
    time_domain = dfid.metrics.nee_db(noise - delayed, noise)
    assert np.all(time_domain > -3)  # a 40-sample delay ruins the time-domain match
    assert np.all(spectral_nee_db(delayed, noise, FS) < -30)
    # Half the amplitude: the ASD halves, so the spectral NEE is (1 - 0.5)² exactly.
    assert spectral_nee(0.5 * noise, noise, FS) == pytest.approx([0.25, 0.25], rel=1e-12)
    assert spectral_nee(np.zeros_like(noise), noise, FS) == pytest.approx([1.0, 1.0])


def test_spectral_nee_sums_only_the_band(noise):
    # An error confined to 4.5-5.5 kHz counts in the full band, not in 60 Hz - 4 kHz.
    t = np.arange(noise.shape[0]) / FS
    tone = 0.3 * np.sin(2 * np.pi * 5000 * t)[:, None]
    full = spectral_nee_db(noise + tone, noise, FS)
    band = spectral_nee_db(noise + tone, noise, FS, band=(60.0, 4000.0))
    assert np.all(band < full - 20)
    with pytest.raises(dfid.ShapeError, match="band"):
        spectral_nee(noise, noise, FS, band=(7000.0, 8000.0))


def test_drift_and_latency_are_estimated_and_removed(noise):
    from dfid.alignment import resample

    k = noise.shape[0]
    drift, latency = 80e-6, 23.4  # 80 ppm: the delay grows by 1.6 samples over the record
    # measured[n] = reference at n (1 + drift) - latency, as the room's DAQ records
    measured = resample(noise, np.arange(k) * (1 + drift) - latency)
    plain = dfid.align(measured, noise, fs=FS)
    fixed = dfid.align(measured, noise, fs=FS, drift=True)
    # Aligned: reference[m] = measured at (m + latency) / (1 + drift).
    assert fixed.drift == pytest.approx(1 / (1 + drift) - 1, abs=2e-6)
    assert fixed.lag == pytest.approx(latency / (1 + drift), abs=0.02)
    inner = slice(500, -500)
    nee_plain = dfid.metrics.nee_db(plain.aligned[inner] - noise[inner], noise[inner]).max()
    nee_fixed = dfid.metrics.nee_db(fixed.aligned[inner] - noise[inner], noise[inner]).max()
    assert nee_fixed < -45 and nee_fixed < nee_plain - 20
    with pytest.raises(dfid.ParameterError, match="windows"):
        dfid.align(measured[:500], noise[:500], fs=FS, drift=True)


def test_resample_is_band_limited_interpolation(noise):
    from dfid.alignment import resample

    # Whole positions give the samples back; half positions match an FFT-domain shift.
    assert np.allclose(resample(noise, np.arange(100, 200)), noise[100:200], atol=1e-12)
    half = resample(noise, np.arange(noise.shape[0]) + 0.5)
    assert np.allclose(half[2000:-2000], shift(noise, 0.5)[2000:-2000], atol=2e-3 * noise.std())
    assert np.all(resample(noise, [-100.0, 1e6]) == 0)


def test_an_alignment_knows_which_samples_it_recorded(noise):
    a = dfid.align(shift(noise, -250.5), noise, fs=FS)  # 250.5 samples late
    assert a.recorded[:-251].all() and not a.recorded[-251:].any()
    early = dfid.align(shift(noise, 40.0), noise, fs=FS)
    assert not early.recorded[:40].any() and early.recorded[40:].all()


def test_an_aligned_rig_fills_what_the_acquisition_did_not_record_with_the_model(noise):
    # An acquisition 40 samples late, advanced to line up with the model: its last 40
    # samples were never recorded. They came back as zeros, and the error a method saw
    # there was the whole target; Newton ILC drove the record's end toward the limits.
    from dfid.acoustic import AlignedRig
    from dfid.rig import ModelRig

    rng = np.random.default_rng(3)
    taps = np.zeros((1, 1, 48))
    taps[0, 0, :8] = rng.standard_normal(8)
    late = np.zeros((1, 1, 48))
    late[0, 0, 40:] = 1.01 * taps[0, 0, :8]  # the rig 1 % above the model
    model = dfid.FirModel(taps, FS)
    u = noise[:, :1]
    y = AlignedRig(ModelRig(dfid.FirModel(late, FS)), model, drift=False).run(u)
    predicted = model.simulate(u)
    np.testing.assert_array_equal(y[-40:], predicted[-40:])
    peak = np.abs(predicted).max()
    np.testing.assert_allclose(y[:-40], 1.01 * predicted[:-40], atol=1e-4 * peak)  # measured
