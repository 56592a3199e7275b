from __future__ import annotations

import numpy as np
import pytest
import scipy.signal

from dfid import FirModel, ShapeError

from conftest import random_fir


@pytest.fixture
def bank():
    rng = np.random.default_rng(0)
    return FirModel(random_fir(rng, 3, 2, 64), fs=100.0), rng.standard_normal((1_000, 2))


def test_simulate_equals_scipy_lfilter(bank):
    model, x = bank
    want = np.stack(
        [
            sum(scipy.signal.lfilter(model.taps[n, m], [1.0], x[:, m]) for m in range(2))
            for n in range(3)
        ],
        axis=1,
    )
    np.testing.assert_allclose(model.simulate(x), want, rtol=0, atol=1e-12)


def test_blocks_with_state_equal_the_whole_record(bank):
    model, x = bank
    whole = model.simulate(x)
    zi = np.zeros((model.n_taps - 1, 2))
    parts = []
    for block in np.array_split(x, [10, 11, 500, 700]):
        y, zi = model.simulate(block, zi, return_state=True)
        parts.append(y)
    np.testing.assert_allclose(np.vstack(parts), whole, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(zi, x[-(model.n_taps - 1) :])


def test_frf_equals_scipy_freqz(bank):
    model, _ = bank
    f = np.linspace(0, 50, 77)
    H = model.frf(f)
    assert H.shape == (77, 3, 2)
    for n in range(3):
        for m in range(2):
            _, h = scipy.signal.freqz(model.taps[n, m], worN=f, fs=100.0)
            np.testing.assert_allclose(H[:, n, m], h, rtol=1e-12, atol=1e-12)


def _literal_frf(taps, f, fs):
    """Eq 2.30 term by term: Σ_q taps[..., q] e^{-j 2π f q / fs}."""
    q = np.arange(taps.shape[-1])
    return np.stack([(taps * np.exp(-2j * np.pi * fk * q / fs)).sum(axis=-1) for fk in f])


def test_frf_on_a_dft_grid_shorter_than_the_taps_is_the_literal_sum():
    """Lines on k fs / n with n below the number of taps (the FFT path folds the taps), the
    negative lines and those past Nyquist too."""
    rng = np.random.default_rng(3)
    model = FirModel(rng.standard_normal((2, 3, 300)), fs=200.0)
    f = np.concatenate([np.fft.rfftfreq(100, 1 / 200.0), -np.arange(1, 40) * 2.0, [150.0, 398]])
    np.testing.assert_allclose(model.frf(f), _literal_frf(model.taps, f, 200.0), atol=1e-9)


def test_frf_off_any_grid_is_the_literal_sum_block_by_block(monkeypatch):
    import dfid.models

    monkeypatch.setattr(dfid.models, "_DIRECT_BLOCK", 500)  # 5 lines a block of 100 taps
    rng = np.random.default_rng(4)
    model = FirModel(rng.standard_normal((1, 2, 100)), fs=50.0)
    f = np.sort(rng.uniform(0, 25, 23))
    assert dfid.models._dft_length(f, 50.0) is None
    np.testing.assert_allclose(model.frf(f), _literal_frf(model.taps, f, 50.0), atol=1e-9)


def test_one_dimensional_and_list_inputs_are_one_channel():
    model = FirModel(np.array([[[1.0, 0.5]]]), fs=1.0)
    np.testing.assert_array_equal(model.simulate([1, 0, 0]), [[1.0], [0.5], [0.0]])
    np.testing.assert_array_equal(
        model.simulate(np.array([1.0, 0, 0], dtype=np.float32)), [[1.0], [0.5], [0.0]]
    )
    strided = np.zeros((6, 1))[::2]
    assert model.simulate(strided).shape == (3, 1)


def test_shapes_are_checked(bank):
    model, x = bank
    with pytest.raises(ShapeError, match="3 channel"):
        model.simulate(np.zeros((10, 3)))
    with pytest.raises(ShapeError, match="zi"):
        model.simulate(x, np.zeros((5, 2)))
    with pytest.raises(ShapeError):
        FirModel(np.zeros((2, 2)), fs=1.0)
