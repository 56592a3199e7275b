from __future__ import annotations

import numpy as np
import pytest
import scipy.signal

from dfid import ParameterError, signals


def _band_level_db(x, fs, lo, hi):
    f, p = scipy.signal.welch(x, fs, nperseg=8192, axis=0)
    band = (f >= lo) & (f <= hi)
    return 10 * np.log10(p[band].mean())


def test_white_pink_noise_has_the_fig_2_3_spectrum():
    fs = 1000.0
    x = signals.white_pink_noise(200.0, fs, f1=5.0, f2=150.0, rms=2.0, channels=2, seed=0)
    assert x.shape == (200_000, 2)
    np.testing.assert_allclose(np.sqrt(np.mean(x**2, axis=0)), 2.0)
    assert abs(np.corrcoef(x.T)[0, 1]) < 0.02  # independent channels
    flat = _band_level_db(x[:, 0], fs, 1.0, 4.0) - _band_level_db(x[:, 0], fs, 0.3, 0.8)
    assert abs(flat) < 1.0
    # -20 dB/decade in amplitude between f1 and f2: 10 Hz → 100 Hz drops 20 dB.
    slope = _band_level_db(x[:, 0], fs, 95, 105) - _band_level_db(x[:, 0], fs, 9.5, 10.5)
    assert slope == pytest.approx(-20.0, abs=1.0)
    beyond = _band_level_db(x[:, 0], fs, 290, 310) - _band_level_db(x[:, 0], fs, 145, 155)
    assert beyond < -20  # much faster than -20 dB/decade (which would give -6 dB)
    again = signals.white_pink_noise(200.0, fs, rms=2.0, channels=2, seed=0)
    np.testing.assert_array_equal(x, again)


def test_iso8608_road_has_the_class_psd():
    fs, v = 200.0, 20.0
    x = signals.iso8608_road(500.0, fs, speed=v, road_class="D", seed=1)[:, 0]
    f, p = scipy.signal.welch(x, fs, nperseg=2**14)
    n = f / v  # spatial frequency, cycles/m
    band = (n > 0.05) & (n < 2.0)
    # G_d(n) = G_d(n0) (n / n0)^-2, G(f) = G_d(n) / v; class D: 1024e-6 m³.
    want = 1024e-6 * (n[band] / 0.1) ** -2 / v
    ratio_db = 10 * np.log10(p[band] / want)
    assert abs(np.median(ratio_db)) < 0.5
    a = signals.iso8608_road(500.0, fs, speed=v, road_class="A", seed=1)
    np.testing.assert_allclose(np.std(x) / np.std(a), 8.0, rtol=1e-9)  # 4 classes, 6 dB each
    with pytest.raises(ParameterError, match="A-H"):
        signals.iso8608_road(1.0, fs, speed=v, road_class="Z")


def test_chirp_sweeps_linearly():
    fs = 8000.0
    x = signals.chirp(2.0, fs, 100.0, 1000.0, amplitude=0.5)[:, 0]
    assert np.abs(x).max() == pytest.approx(0.5, abs=1e-3)
    analytic = scipy.signal.hilbert(x)
    inst = np.diff(np.unwrap(np.angle(analytic))) * fs / (2 * np.pi)
    t = np.arange(inst.size) / fs
    middle = slice(2000, -2000)
    np.testing.assert_allclose(inst[middle], 100 + 450 * t[middle], atol=5.0)
    with pytest.raises(ParameterError, match="alias"):
        signals.chirp(1.0, 1000.0, 10.0, 600.0)


def test_taper_starts_and_ends_at_zero_and_leaves_the_middle():
    x = np.ones((1000, 2))
    y = signals.taper(x, 100.0, 1.0)
    assert y[0].tolist() == [0.0, 0.0] and y[-1, 0] < 1e-3
    np.testing.assert_array_equal(y[100:-100], 1.0)
    assert np.all(np.diff(y[:100, 0]) >= 0)
    with pytest.raises(ParameterError):
        signals.taper(x, 100.0, 6.0)
