"""Target preparation: detrending, zero-phase band limits, resampling and tapers against
scipy, and the drop-out and spike checks on the cases a failing channel makes."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.signal

from dfid import ParameterError, io
from dfid.prepare import TargetDefectError, check, prepare

FS = 1000.0


def road(seconds: float = 10.0, seed: int = 0, channels: int = 2) -> np.ndarray:
    rng = np.random.default_rng(seed)
    sos = scipy.signal.butter(4, [1.0, 40.0], "bandpass", fs=FS, output="sos")
    return scipy.signal.sosfiltfilt(sos, rng.standard_normal((int(seconds * FS), channels)), axis=0)


def test_detrend_removes_offset_and_drift():
    x = road()
    t = np.arange(x.shape[0]) / FS
    drifted = x + 0.3 + 0.05 * t[:, None]
    flat = prepare(drifted, FS, detrend="linear").data
    np.testing.assert_allclose(flat, scipy.signal.detrend(drifted, axis=0), rtol=1e-12)
    assert abs(flat.mean()) < 1e-12
    offset = prepare(x + 2.0, FS).data  # the default removes the mean
    np.testing.assert_allclose(offset, x - x.mean(axis=0), atol=1e-12)
    np.testing.assert_array_equal(prepare(x + 2.0, FS, detrend="none").data, x + 2.0)


def test_the_band_pass_is_zero_phase_and_removes_what_is_outside():
    t = np.arange(20_000) / FS
    inside, below, above = (np.sin(2 * np.pi * f * t) for f in (20.0, 0.2, 300.0))
    x = np.column_stack([inside + below + above])
    y = prepare(x, FS, detrend="none", band=(2.0, 100.0)).data[:, 0]
    middle = slice(4000, 16_000)
    # What remains is the in-band sine, in phase (no delay) and at full amplitude.
    assert np.max(np.abs(y[middle] - inside[middle])) < 2e-3
    low = prepare(x, FS, detrend="none", band=(None, 100.0)).data[:, 0]
    assert np.max(np.abs(low[middle] - (inside + below)[middle])) < 2e-3
    with pytest.raises(ParameterError, match="band edges"):
        prepare(x, FS, band=(2.0, 600.0))
    with pytest.raises(ParameterError, match="increasing"):
        prepare(x, FS, band=(50.0, 20.0))


def test_resampling_to_the_rigs_rate_matches_resample_poly():
    x = road(seed=1)
    history = io.TimeHistory(x, 1024.0, ("a", "b"), ("m/s^2", "m/s^2"))
    out = prepare(history, rig_fs=1000.0, detrend="none")
    assert out.fs == 1000.0 and out.names == ("a", "b") and out.units == history.units
    want = scipy.signal.resample_poly(x, 125, 128, axis=0)
    np.testing.assert_allclose(out.data, want, rtol=1e-12)
    t = np.arange(20_480) / 1024.0
    sine = np.sin(2 * np.pi * 10 * t)[:, None]
    back = prepare(sine, 1024.0, rig_fs=1000.0, detrend="none").data[:, 0]
    truth = np.sin(2 * np.pi * 10 * np.arange(back.size) / 1000.0)
    assert np.max(np.abs(back - truth)[500:-500]) < 1e-3
    with pytest.raises(ParameterError, match="fraction"):
        prepare(x, 1000.0, rig_fs=1000.0 * np.pi)


def test_a_taper_fades_in_and_out_last():
    x = np.ones((5000, 1))
    y = prepare(x, FS, detrend="none", taper_seconds=0.5, dropout=None).data[:, 0]
    assert y[0] == 0.0 and y[-1] == pytest.approx(0.0, abs=1e-5)
    assert np.all(y[500:4500] == 1.0) and np.all(np.diff(y[:500]) > 0)


def test_a_dropout_is_found_with_its_channel_and_sample():
    x = road()
    x[3000:3200, 1] = x[3000, 1]  # the sensor holds its last value for 0.2 s
    with pytest.raises(TargetDefectError, match=r"ch2: a drop-out: .* 0\.2 s from sample 3000"):
        prepare(io.TimeHistory(x, FS), detrend="none")
    x[3000:3200, 1] = 0.0
    check(x, FS, dropout=0.5)  # shorter than asked: fine
    resting = road()
    resting[:2000] = 0.0  # a record that starts at rest is no drop-out
    resting[-1000:] = 0.0
    check(resting, FS)


def test_a_spike_is_found_but_a_shock_is_not():
    x = road(seed=2)
    x[4321, 0] += 5 * np.abs(x).max()
    with pytest.raises(TargetDefectError, match="channel 0: a spike: sample 4321"):
        check(x, FS)
    shock = road(seed=3)
    t = np.arange(40) / FS
    shock[5000:5040, 1] += 50 * np.sin(np.pi * t / 0.04)  # a 40 ms half-sine is physics
    check(shock, FS)
    check(x, FS, spike=None)  # skipped on request
