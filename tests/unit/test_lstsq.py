from __future__ import annotations

import numpy as np
import pytest

from dfid import FirModel, SingularError, ident

from conftest import FS, random_fir


def test_equals_numpy_lstsq_on_the_prewindowed_data_matrix():
    rng = np.random.default_rng(0)
    k, q = 400, 12
    x = rng.standard_normal((k, 2))
    d = rng.standard_normal((k, 1))
    cols = [np.r_[np.zeros(j), x[: k - j, m]] for m in range(2) for j in range(q)]
    h, *_ = np.linalg.lstsq(np.column_stack(cols), d[:, 0], rcond=None)
    model = ident.lstsq(x, d, q, fs=FS)
    np.testing.assert_allclose(model.taps[0].ravel(), h, rtol=1e-9, atol=1e-12)


def test_recovers_a_mimo_fir_exactly():
    rng = np.random.default_rng(1)
    truth = FirModel(random_fir(rng, 3, 2, 40), FS)
    x = rng.standard_normal((3_000, 2))
    model = ident.lstsq(x, truth.simulate(x), 40, fs=FS)
    assert np.abs(model.taps - truth.taps).max() < 1e-10


def test_ridge_resolves_inputs_that_cannot_be_told_apart():
    rng = np.random.default_rng(2)
    u = rng.standard_normal(500)
    x = np.column_stack([u, u])  # two actuators always playing the same drive
    h = random_fir(rng, 1, 1, 8)[0, 0]
    d = np.convolve(u, h)[:500]
    with pytest.raises(SingularError, match="ridge"):
        ident.lstsq(x, d, 8, fs=FS)
    model = ident.lstsq(x, d, 8, fs=FS, ridge=1e-10)
    # The minimum-norm answer shares the path equally between the two inputs.
    np.testing.assert_allclose(model.taps[0, 0], h / 2, atol=1e-6)
    np.testing.assert_allclose(model.taps[0, 1], h / 2, atol=1e-6)


def test_a_model_that_fits_noise_is_reported():
    import warnings

    from dfid import benches
    from dfid.ident import NoiseFitWarning

    drive = benches.spring_identification_drive(fs=1000.0)
    clean = benches.mild_cubic()
    with pytest.warns(NoiseFitWarning, match="fits noise"):
        ident.lstsq(drive, clean.with_noise(40.0, seed=1).run(drive), 1000, fs=1000.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error", NoiseFitWarning)
        ident.lstsq(drive, clean.run(drive), 1000, fs=1000.0)
        ident.lstsq(drive, clean.with_noise(60.0, seed=1).run(drive), 1000, fs=1000.0)


def _band_limited(rng: np.random.Generator, k: int) -> np.ndarray:
    """White noise low-passed to 0.2 of the sample rate: nothing above 0.3 of it."""
    import scipy.signal

    sos = scipy.signal.butter(12, 0.2 * FS, fs=FS, output="sos")
    return scipy.signal.sosfiltfilt(sos, rng.standard_normal((k, 1)), axis=0)


def test_auto_ridge_is_the_smallest_that_fits_no_noise_where_the_drive_had_none():
    rng = np.random.default_rng(3)
    truth = FirModel(random_fir(rng, 1, 1, 64), FS)
    u = _band_limited(rng, 20_000)
    y = truth.simulate(u)
    y = y + 10 ** (-40 / 20) * y.std() * rng.standard_normal(y.shape)  # 40 dB SNR
    ridge, model = ident.select_ridge(u, y, 64, fs=FS)
    assert ridge > ident.RIDGES[0]
    i = ident.RIDGES.index(ridge)
    assert ident.dead_band_excess(model, u)[0] <= 0
    smaller = ident.lstsq(u, y, 64, fs=FS, ridge=ident.RIDGES[i - 1])
    assert ident.dead_band_excess(smaller, u)[0] > 0
    auto = ident.lstsq(u, y, 64, fs=FS, ridge="auto")
    assert np.array_equal(auto.taps, model.taps)
    assert np.array_equal(auto.taps, ident.lstsq(u, y, 64, fs=FS, ridge=ridge).taps)


def test_the_noise_fit_warning_names_the_ridge_to_use():
    from dfid import benches

    drive = benches.spring_identification_drive(fs=1000.0)
    y = benches.mild_cubic().with_noise(40.0, seed=1).run(drive)
    ridge, _ = ident.select_ridge(drive, y, 1000, fs=1000.0)
    assert ridge > 1e-9
    with pytest.warns(ident.NoiseFitWarning, match=f'ridge="auto" chooses {ridge:g} here'):
        ident.lstsq(drive, y, 1000, fs=1000.0, ridge=1e-9)


def test_auto_ridge_keeps_the_smallest_on_a_clean_record():
    rng = np.random.default_rng(4)
    truth = FirModel(random_fir(rng, 2, 2, 30), FS)
    u = rng.standard_normal((5_000, 2))
    ridge, model = ident.select_ridge(u, truth.simulate(u), 30, fs=FS)
    assert ridge == ident.RIDGES[0]
    assert np.abs(model.taps - truth.taps).max() < 1e-6


def test_a_ridge_is_a_number_or_auto():
    from dfid import ParameterError

    u = np.random.default_rng(5).standard_normal((300, 1))
    with pytest.raises(ParameterError, match="auto"):
        ident.lstsq(u, u, 4, fs=FS, ridge="best")
