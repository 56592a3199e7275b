from __future__ import annotations

import warnings

import numpy as np
import pytest
import scipy.signal

from dfid import FirModel, ParameterError, ShapeError, SimulatedRig, benches, ident

from conftest import FS, random_fir


@pytest.fixture(scope="module")
def two_by_two():
    rng = np.random.default_rng(0)
    truth = FirModel(random_fir(rng, 2, 2, 32), FS)
    x = rng.standard_normal((2**16, 2))
    return truth, x, truth.simulate(x)


def test_siso_orientation_matches_scipy_csd():
    rng = np.random.default_rng(1)
    x = rng.standard_normal(2**14)
    y = np.convolve(x, [0.0, 1.0, 0.5, -0.25])[: x.size]
    frf = ident.h1(x, y, FS, nperseg=1024)
    f, pxy = scipy.signal.csd(x, y, FS, nperseg=1024)
    _, pxx = scipy.signal.welch(x, FS, nperseg=1024)
    np.testing.assert_allclose(frf.freqs, f)
    np.testing.assert_allclose(frf.H[1:, 0, 0], (pxy / pxx)[1:], rtol=1e-9)
    _, coh = scipy.signal.coherence(x, y, FS, nperseg=1024)
    np.testing.assert_allclose(frf.coherence[1:, 0], coh[1:], rtol=1e-9, atol=1e-12)


def test_recovers_a_known_2x2_fir(two_by_two):
    truth, x, y = two_by_two
    frf = ident.h1(x, y, FS, nperseg=1024)
    exact = truth.frf(frf.freqs)
    err = np.abs(frf.H - exact).max() / np.abs(exact).max()
    assert err < 2e-2  # leakage of the 32-tap filters into 1024-point segments
    assert frf.coherence[1:].min() > 0.99  # noise free and linear (DC is detrended away)


def test_swapping_the_cross_spectral_index_order_would_be_caught(two_by_two):
    truth, x, y = two_by_two
    frf = ident.h1(x, y, FS, nperseg=1024)
    exact = truth.frf(frf.freqs)
    wrong = frf.H.transpose(0, 2, 1)  # H oriented (F, M, N): the classic mistake
    assert np.abs(wrong - exact).max() > 10 * np.abs(frf.H - exact).max()


def test_multiple_coherence_drops_with_noise_and_nonlinearity(two_by_two):
    truth, x, y = two_by_two
    rng = np.random.default_rng(2)
    noisy = ident.h1(x, y + 0.5 * y.std() * rng.standard_normal(y.shape), FS, nperseg=1024)
    assert noisy.coherence.mean() < 0.9
    drive = 4000 * rng.standard_normal((2**16, 1)) - 5000
    nonlinear = ident.h1(drive, benches.harsh_cubic().run(drive), FS, nperseg=4096)
    linear = ident.h1(drive, benches.linear().run(drive), FS, nperseg=4096)
    band = (nonlinear.freqs > 0.5) & (nonlinear.freqs < 20)
    # The linear bench falls short of 1 only by the leakage of its memory across segments.
    assert linear.coherence[band].min() > 0.98
    deficit = (1 - nonlinear.coherence[band]).mean() / (1 - linear.coherence[band]).mean()
    assert deficit > 2


def test_records_are_averaged_with_coherence_weights(two_by_two):
    truth, x, y = two_by_two
    rng = np.random.default_rng(3)
    clean = (x[:20_000], y[:20_000])
    noisy = (x[20_000:40_000], y[20_000:40_000] + 2 * y.std() * rng.standard_normal((20_000, 2)))
    both = ident.h1([clean[0], noisy[0]], [clean[1], noisy[1]], FS, nperseg=1024)
    alone = ident.h1(noisy[0], noisy[1], FS, nperseg=1024)
    exact = truth.frf(both.freqs)
    assert np.abs(both.H - exact).mean() < np.abs(alone.H - exact).mean()
    assert both.coherent(0.5).any()
    with pytest.raises(ShapeError):
        ident.h1([x, x], [y], FS)


def test_h2_and_hv_match_scipys_spectra_for_siso():
    rng = np.random.default_rng(2)
    x = rng.standard_normal(2**14)
    y = np.convolve(x, [0.0, 1.0, 0.5, -0.25])[: x.size] + 0.3 * rng.standard_normal(x.size)
    x_noisy = x + 0.2 * rng.standard_normal(x.size)
    _, pxx = scipy.signal.welch(x_noisy, FS, nperseg=1024)
    _, pyy = scipy.signal.welch(y, FS, nperseg=1024)
    _, pxy = scipy.signal.csd(x_noisy, y, FS, nperseg=1024)  # E[X* Y]
    h2 = ident.frf(x_noisy, y, FS, estimator="h2", nperseg=1024)
    np.testing.assert_allclose(h2.H[1:, 0, 0], (pyy / pxy.conj())[1:], rtol=1e-9)
    # Hv in closed form: S_yu / (S_uu - λ₋), λ₋ the smaller eigenvalue of the 2x2 matrix.
    lam = 0.5 * (pxx + pyy - np.sqrt((pxx - pyy) ** 2 + 4 * np.abs(pxy) ** 2))
    hv = ident.frf(x_noisy, y, FS, estimator="hv", nperseg=1024)
    np.testing.assert_allclose(hv.H[1:, 0, 0], (pxy / (pxx - lam))[1:], rtol=1e-8)


def test_the_three_estimators_agree_without_noise_and_split_with_it():
    # A static 2x2 mixing: no leakage, so without noise every estimator is exact.
    rng = np.random.default_rng(4)
    g = np.array([[1.0, 0.4], [-0.3, 0.8]])
    x = rng.standard_normal((2**16, 2))
    y = x @ g.T
    want = np.broadcast_to(g, (513, 2, 2))
    for e in ident.ESTIMATORS:
        got = ident.frf(x, y, FS, estimator=e, nperseg=1024).H
        np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-9, err_msg=e)
    rng = np.random.default_rng(5)
    noisy_in = x + 0.3 * rng.standard_normal(x.shape)  # the drive measured with noise
    noisy_out = y + 0.3 * np.std(y, axis=0) * rng.standard_normal(y.shape)

    def gain_bias(est, u, v):
        h = ident.frf(u, v, FS, estimator=est, nperseg=1024).H
        return float(np.median(np.abs(h) / np.abs(want)))

    # Input noise: H1 biased low by 1/(1+0.09), H2 unbiased; output noise: the reverse.
    assert gain_bias("h1", noisy_in, y) == pytest.approx(1 / 1.09, rel=0.02)
    assert gain_bias("h2", noisy_in, y) == pytest.approx(1.0, rel=0.02)
    assert gain_bias("h1", x, noisy_out) == pytest.approx(1.0, rel=0.02)
    assert gain_bias("h2", x, noisy_out) > 1.03
    assert 1 / 1.09 < gain_bias("hv", noisy_in, y) <= 1.01


def test_estimator_arguments_are_checked(two_by_two):
    _, x, y = two_by_two
    with pytest.raises(ParameterError, match="estimator"):
        ident.frf(x, y, FS, estimator="h3")
    with pytest.raises(ParameterError, match="at least as many outputs"):
        ident.frf(x, y[:, :1], FS, estimator="h2")


def test_the_noise_floor_and_a_weak_identification_drive():
    rig = benches.linear()
    noisy = SimulatedRig(rig.plant, noise_rms=1e-5, seed=1)
    floor = ident.noise_floor(noisy, 5.0)
    assert floor.rms[0] == pytest.approx(1e-5, rel=0.02)
    assert floor.psd.shape == (floor.freqs.size, 1)
    # White noise: its PSD integrates back to its variance.
    assert np.trapezoid(floor.psd[:, 0], floor.freqs) == pytest.approx(1e-10, rel=0.05)
    drive = benches.spring_identification_drive()
    strong = floor.check(noisy.run(drive))
    assert strong[0] > 60
    with pytest.warns(ident.WeakDriveWarning, match=r"output 0 \(1\d\.\d dB\)"):
        floor.check(noisy.run(1e-3 * drive), names=None)


def test_a_rest_record_without_noise_is_flagged():
    # A bench's snr_db noise scales with its response, so at rest there is none: the floor
    # is zero and every drive clears it. A DAQ that returns zeros looks the same.
    rig = benches.quarter_car().with_noise(40.0, seed=1)
    with pytest.warns(ident.SilentFloorWarning, match=r"exactly, on .+, .+, .+: a converter"):
        floor = ident.noise_floor(rig, 2.0)
    assert np.all(floor.rms == 0)
    with warnings.catch_warnings():
        warnings.simplefilter("error", ident.SilentFloorWarning)
        ident.noise_floor(SimulatedRig(benches.linear().plant, noise_rms=1e-9, seed=1), 2.0)


def test_uncovered_finds_target_energy_the_drive_never_excited():
    from dfid.campaign import lifecycle
    from dfid.io import TimeHistory

    fs = 1000.0
    rng = np.random.default_rng(0)
    sos = scipy.signal.butter(6, [20.0, 100.0], "bandpass", fs=fs, output="sos")
    drive = scipy.signal.sosfiltfilt(sos, rng.standard_normal((20_000, 2)), axis=0)
    inside = scipy.signal.sosfiltfilt(sos, rng.standard_normal(20_000))
    sine = np.sin(2 * np.pi * 5.0 * np.arange(20_000) / fs)
    target = np.column_stack([sine, inside])
    fraction, band = ident.uncovered(drive, target, fs)
    share = np.sum(sine**2) / np.sum(target**2)  # the 5 Hz sine's share of the energy
    assert fraction == pytest.approx(share, rel=0.02)
    assert band[0] <= 5.0 <= band[1] and band[1] - band[0] < 2.0
    assert ident.uncovered(drive, target[:, 1:], fs)[0] < 1e-4
    with pytest.warns(ident.UncoveredTargetWarning, match=r"\d+\.\d % of the target's energy"):
        lifecycle._check_coverage(drive, TimeHistory(target, fs), fs)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        lifecycle._check_coverage(drive, TimeHistory(target[:, 1:], fs), fs)


def test_uncovered_names_a_band_when_the_energy_is_spread_thin():
    """Target energy spread over hundreds of unexcited lines, none holding 1 % of it (a
    road load's broad band above a narrow identification drive), has a band too."""
    fs = 1000.0
    rng = np.random.default_rng(1)
    sos = scipy.signal.butter(6, [20.0, 40.0], "bandpass", fs=fs, output="sos")
    drive = scipy.signal.sosfiltfilt(sos, rng.standard_normal((20_000, 1)), axis=0)
    wide = scipy.signal.butter(4, [100.0, 400.0], "bandpass", fs=fs, output="sos")
    target = scipy.signal.sosfiltfilt(wide, rng.standard_normal((20_000, 1)), axis=0)
    fraction, band = ident.uncovered(drive, target, fs)
    assert fraction > 0.99
    assert 80.0 <= band[0] <= 110.0 and 390.0 <= band[1] <= 420.0
