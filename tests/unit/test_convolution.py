"""Block (overlap-save) FFT products against the literal Rust loops and direct sums, on
records many blocks long, and their working memory."""

from __future__ import annotations

import tracemalloc

import numpy as np
import pytest

import dfid
from dfid import FirModel, _core, ident
from dfid.convolution import BlockFir, WindowedCirculant, block_size, correlations
from dfid.operator import ModelOperator

from conftest import FS, random_fir

Q = 120  # block of 1024 samples: the records below span 10-40 blocks


@pytest.fixture(scope="module")
def bank():
    rng = np.random.default_rng(3)
    taps = random_fir(rng, 3, 2, Q)
    k = 23 * block_size(Q, 10**6) + 17  # not a whole number of blocks
    return FirModel(taps, FS), rng.standard_normal((k, 2)), rng.standard_normal((k, 3))


def relative(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.abs(a - b).max() / np.abs(b).max())


def test_block_filtering_equals_the_direct_form(bank):
    model, u, _ = bank
    direct, zf = _core.fir_apply(model.taps, u, None)
    assert relative(model.simulate(u), direct) < 1e-12
    zi = np.random.default_rng(4).standard_normal((Q - 1, 2))
    direct_zi, zf_zi = _core.fir_apply(model.taps, u, zi)
    y, state = model.simulate(u, zi, return_state=True)
    assert relative(y, direct_zi) < 1e-12
    np.testing.assert_array_equal(state, zf_zi)


def test_a_non_causal_kernel_and_a_periodic_record():
    rng = np.random.default_rng(5)
    kernel = rng.standard_normal((9, 1, 1))
    x = rng.standard_normal((3000, 1))
    shift = 4
    expect = np.zeros(3000)
    for j in range(9):
        d = j - shift  # y[t] = Σ_j h[j] x[t - d]
        lo, hi = max(d, 0), 3000 + min(d, 0)
        expect[lo:hi] += kernel[j, 0, 0] * x[lo - d : hi - d, 0]
    conv = BlockFir(kernel, shift, 3000)
    np.testing.assert_allclose(conv(x)[:, 0], expect, atol=1e-12)
    circular = sum(kernel[j, 0, 0] * np.roll(x[:, 0], j - shift) for j in range(9))
    np.testing.assert_allclose(conv(x, wrap=True)[:, 0], circular, atol=1e-12)


@pytest.mark.parametrize("wrap", [False, True])
def test_the_block_adjoint_is_the_literal_pulse_train_pass(bank, wrap):
    model, _, e = bank
    k = e.shape[0]
    mu = np.random.default_rng(6).uniform(0.5, 1.5, (3, 2))
    literal = _core.pt_batch_pass(model.taps, mu, np.zeros((k, 2)), e, wrap)
    op = ModelOperator(model, k, wrap=wrap)
    assert relative(op.adjoint(e, weights=mu), literal) < 1e-9
    uniform = _core.pt_batch_pass(model.taps, np.full((3, 2), 0.7), np.zeros((k, 2)), e, wrap)
    assert relative(op.adjoint(e, weights=np.full((3, 2), 0.7)), uniform) < 1e-9


def test_literal_and_fast_pt_passes_agree_over_many_blocks(bank):
    model, u, e = bank
    target = np.ones((u.shape[0], 3))
    # The literal loop takes one step per path; so must the FFT pass it is checked against.
    fast, literal = dfid.PTFxLMS(model, step="svd"), dfid.PTFxLMS(model, fast=False)
    fast.start(target, FS)
    literal.start(target, FS)
    a, b = fast.pass_(u, e), literal.pass_(u, e)
    assert np.abs(a - b).max() <= 1e-9 * np.abs(b - u).max()


@pytest.mark.parametrize(
    ("outputs", "inputs", "taps", "samples", "wrap"),
    [
        (3, 2, 40, 5000, False),
        (3, 2, 40, 5000, True),
        (2, 3, 50, 30, False),
        (2, 2, 20, 45, True),
        (2, 2, 30, 45, True),
        (1, 1, 1, 100, False),
    ],
)
def test_the_normal_operator_is_the_adjoint_of_the_response(outputs, inputs, taps, samples, wrap):
    rng = np.random.default_rng(12)
    model = FirModel(rng.standard_normal((outputs, inputs, taps)), FS)
    op = ModelOperator(model, samples, wrap=wrap)
    u = rng.standard_normal((samples, inputs))
    periods = -(-taps // samples) + 1
    if wrap:  # the steady response to the periodic drive, and that response continued
        z = model.simulate(np.tile(u, (periods, 1)))[-samples:]
        after = np.tile(z, (periods, 1))
    else:  # the response from rest, zero past the record
        z = model.simulate(u)
        after = np.vstack([z, np.zeros((taps, outputs))])
    literal = sum(after[j : j + samples] @ model.taps[:, :, j] for j in range(taps))
    assert relative(op.normal(u), literal) < 1e-12
    assert relative(op.normal(u, 0.3), literal + 0.3 * u) < 1e-12


def test_correlations_equal_direct_sums():
    rng = np.random.default_rng(7)
    a, b = rng.standard_normal((5000, 2)), rng.standard_normal((5000, 3))
    r = correlations(a, b, 50, block=256)
    for s in (0, 1, 17, 49):
        direct = a[s:].T @ b[: 5000 - s]
        np.testing.assert_allclose(r[s], direct, rtol=1e-10, atol=1e-9)


def test_block_least_squares_equals_the_literal_sums(bank):
    model, u, _ = bank
    rng = np.random.default_rng(8)
    d = model.simulate(u) + 0.1 * rng.standard_normal((u.shape[0], 3))
    for ridge in (0.0, 1e-3):
        literal = _core.lstsq_fit(u, d, Q, ridge)
        assert relative(ident.lstsq(u, d, Q, fs=FS, ridge=ridge).taps, literal) < 1e-9


def test_the_windowed_circulant_is_symmetric_positive_and_exact_for_a_flat_spectrum():
    rng = np.random.default_rng(9)
    size, k, m = 256, 3000, 2
    freq = size // 2 + 1
    a = rng.standard_normal((freq, m, m)) + 1j * rng.standard_normal((freq, m, m))
    spectrum = np.einsum("fij,fkj->fik", a, a.conj()) + 0.1 * np.eye(m)
    spectrum[0] = spectrum[0].real
    spectrum[-1] = spectrum[-1].real
    op = WindowedCirculant(spectrum, size)
    x, y = rng.standard_normal((k, m)), rng.standard_normal((k, m))
    assert np.vdot(op(x), y) == pytest.approx(np.vdot(x, op(y)), rel=1e-12)
    assert all(np.vdot(v, op(v)) > 0 for v in rng.standard_normal((20, k, m)))
    flat = WindowedCirculant(np.broadcast_to(2.0 * np.eye(m), (freq, m, m)).astype(complex), size)
    np.testing.assert_allclose(flat(x), 2.0 * x, atol=1e-12)


def test_lambda_max_bounds_the_power_iteration_from_above(bank):
    model, u, _ = bank
    op = ModelOperator(model, u.shape[0])
    v = np.random.default_rng(10).standard_normal(u.shape)
    for _ in range(200):
        w = op.normal(v)
        lam = np.vdot(v, w) / np.vdot(v, v)
        v = w / np.linalg.norm(w)
    assert lam <= op.lambda_max() <= 1.03 * lam


@pytest.mark.parametrize("samples", [200_000, 800_000])
def test_products_work_in_a_few_blocks_of_memory(samples):
    rng = np.random.default_rng(11)
    model = FirModel(random_fir(rng, 4, 3, 500), FS)
    u = rng.standard_normal((samples, 3))
    op = ModelOperator(model, samples)
    op.apply(u)  # warm the FFT plans
    tracemalloc.start()
    y = op.apply(u)
    op.adjoint(y)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    signals = y.nbytes + u.nbytes  # the output and the adjoint's output
    assert peak - signals < 64 << 20, f"{(peak - signals) / 2**20:.0f} MiB beyond the signals"


def test_one_filter_for_every_channel_equals_scipy_and_the_diagonal_bank():
    import scipy.signal

    from dfid.exceptions import ShapeError

    rng = np.random.default_rng(3)
    x = rng.standard_normal((5000, 4))
    h = rng.standard_normal(45)
    got = BlockFir(h[:, None, None], 22, x.shape[0])(x)
    want = scipy.signal.oaconvolve(x, h[:, None], mode="same", axes=0)
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12 * np.abs(want).max())
    step = rng.uniform(0.1, 2.0, 257)
    alike = WindowedCirculant(step[:, None, None], 512)(x)
    np.testing.assert_array_equal(alike, WindowedCirculant(step[:, None, None] * np.eye(4), 512)(x))
    with pytest.raises(ShapeError):
        WindowedCirculant(step[:, None, None] * np.eye(4), 512)(x[:, :3])


def test_products_are_the_same_on_one_core_and_on_two(monkeypatch):
    import dfid.convolution

    monkeypatch.setattr(dfid.convolution, "_GROUP_BYTES", 1 << 16)  # many groups of blocks
    rng = np.random.default_rng(13)
    model = FirModel(random_fir(rng, 3, 2, 60), FS)
    u, e = rng.standard_normal((40_000, 2)), rng.standard_normal((40_000, 3))
    size = 512
    a = rng.standard_normal((size // 2 + 1, 2, 2)) + 1j * rng.standard_normal((size // 2 + 1, 2, 2))
    spectrum = np.einsum("fij,fkj->fik", a, a.conj()) + np.eye(2)

    def products():
        op = ModelOperator(model, u.shape[0])
        return op.apply(u), op.adjoint(e), op.normal(u), WindowedCirculant(spectrum, size)(u)

    monkeypatch.setenv("DFID_THREADS", "1")
    one = products()
    monkeypatch.setenv("DFID_THREADS", "2")
    two = products()
    for a, b in zip(one, two, strict=True):
        assert np.array_equal(a, b)
