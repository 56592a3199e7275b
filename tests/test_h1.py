from __future__ import annotations

import numpy as np
import pytest
import scipy.signal

from dfid import FirModel, ShapeError, benches, ident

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
