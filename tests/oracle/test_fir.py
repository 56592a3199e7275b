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
