from __future__ import annotations

import numpy as np
import padasip
import pytest

from dfid import DivergenceError, FirModel, benches, ident, signals

from conftest import BENCHES, FS, random_fir


def test_recovers_a_known_fir_from_white_noise():
    rng = np.random.default_rng(1)
    truth = FirModel(random_fir(rng, 1, 1, 50), FS)
    x = rng.standard_normal((20_000, 1))
    model = ident.lms(x, truth.simulate(x), 50, fs=FS, passes=3)
    err = np.linalg.norm(model.taps - truth.taps) / np.linalg.norm(truth.taps)
    assert err < 1e-8
    assert model.nee_history.shape == (3, 1) and model.prior_nee_history.shape == (3, 1)
    assert model.nee_history[-1, 0] < 1e-15


def test_mimo_identification_recovers_every_path():
    rng = np.random.default_rng(2)
    truth = FirModel(random_fir(rng, 3, 2, 20), FS)
    x = rng.standard_normal((30_000, 2))
    model = ident.lms(x, truth.simulate(x), 20, fs=FS, passes=4)
    assert np.abs(model.taps - truth.taps).max() < 1e-8


def test_same_weights_as_padasip_filterlms():
    rng = np.random.default_rng(3)
    q, k = 16, 3_000
    x = rng.standard_normal(k)
    d = np.convolve(x, rng.standard_normal(q))[:k] + 0.1 * rng.standard_normal(k)
    mu = 0.002
    model = ident.lms(x, d, q, fs=FS, mu=mu, normalized=False)
    # padasip: w += mu' e x with the regressor [x_k, x_{k-1}, ...]; eq 2.25 is 2 mu e x.
    windows = np.lib.stride_tricks.sliding_window_view(np.r_[np.zeros(q - 1), x], q)[:, ::-1]
    f = padasip.filters.FilterLMS(q, mu=2 * mu, w="zeros")
    f.run(d, np.ascontiguousarray(windows))
    np.testing.assert_allclose(model.taps[0, 0], f.w, rtol=1e-10, atol=1e-13)


def test_normalized_and_leaky_variants_converge():
    rng = np.random.default_rng(4)
    truth = FirModel(random_fir(rng, 1, 1, 30), FS)
    x = rng.standard_normal(10_000) * np.linspace(0.1, 10, 10_000)  # non-stationary power
    d = truth.simulate(x)
    nlms = ident.lms(x, d, 30, fs=FS, normalized=True, mu=0.5, passes=2)
    assert np.abs(nlms.taps - truth.taps).max() < 1e-6
    leaky = ident.lms(x, d, 30, fs=FS, normalized=True, mu=0.5, leakage=1e-3)
    # Leakage biases the weights toward zero.
    assert np.linalg.norm(leaky.taps) < np.linalg.norm(truth.taps)


def test_the_default_step_is_stable_on_a_band_limited_mimo_drive():
    # The case: plain LMS at half the eq 2.28 bound diverged here.
    rig = benches.random_mimo(2, 2, 4, seed=3)
    x = signals.white_pink_noise(20, 1000, f1=20, f2=200, channels=2, seed=1)
    y = rig.run(x)
    with pytest.raises(DivergenceError):
        ident.lms(x, y, 30, fs=1000, passes=3, normalized=False, safety=0.5)
    model = ident.lms(x, y, 30, fs=1000, passes=5)
    assert np.all(model.nee(x, y) < 1e-2)
    for seed, band in ((10, (1.0, 20.0)), (11, (5.0, 150.0))):
        rig = benches.random_mimo(3, 2, 6, seed=seed)
        x = signals.white_pink_noise(10, 1000, f1=band[0], f2=band[1], channels=2, seed=seed)
        ident.lms(x, rig.run(x), 30, fs=1000, passes=3)  # no DivergenceError


def test_the_default_is_the_plain_step_guarded_against_a_burst_of_drive():
    # A drive 20 times louder over 2 % of its record: there a window carries 45 times the
    # mean window energy, and the plain step at 0.1 of the eq 2.28 bound overshoots each
    # sample's error 8 times over. The default takes the plain step elsewhere, and there
    # shrinks it so that no sample's correction overshoots.
    rng = np.random.default_rng(12)
    truth = FirModel(random_fir(rng, 1, 1, 20), FS)
    x = rng.standard_normal(20_000)
    x[9_000:9_400] *= 20.0
    d = truth.simulate(x)
    with pytest.raises(DivergenceError):
        ident.lms(x, d, 20, fs=FS, passes=2, normalized=False, safety=0.1)
    model = ident.lms(x, d, 20, fs=FS, passes=2)
    assert np.abs(model.taps - truth.taps).max() < 1e-6 * np.abs(truth.taps).max()
    quiet = x[:8_000], d[:8_000]  # no window above 5 E: the plain LMS's weights
    np.testing.assert_allclose(
        ident.lms(*quiet, 20, fs=FS).taps,
        ident.lms(*quiet, 20, fs=FS, normalized=False, safety=0.1).taps,
        rtol=1e-12,
        atol=1e-15,
    )


def test_a_step_too_large_raises_instead_of_returning_nan():
    rng = np.random.default_rng(5)
    x = rng.standard_normal(5_000)
    d = np.convolve(x, rng.standard_normal(10))[:5_000]
    bound = 1 / (10 * np.mean(x**2))
    with pytest.raises(DivergenceError, match="reduce mu"):
        ident.lms(x, d, 10, fs=FS, mu=10 * bound, normalized=False)
    with pytest.raises(DivergenceError):
        ident.lms(x, d, 10, fs=FS, normalized=True, mu=3.0, eps=0.0)


@pytest.fixture(scope="module")
def bench_fits(identification_drive):
    fits = {}
    for name, make in BENCHES.items():
        rig = make()
        y = rig.run(identification_drive)
        fits[name] = (
            # The thesis's plain LMS at 0.1 of the eq 2.28 bound (Fig 3.8).
            ident.lms(
                identification_drive, y, 1000, fs=FS, passes=30, safety=0.1, normalized=False
            ),
            ident.lstsq(identification_drive, y, 1000, fs=FS),
        )
    return fits


@pytest.mark.slow
def test_bench_identification_is_near_perfect_only_for_the_linear_bench(bench_fits):
    """Thesis Fig 3.8: the linear bench is fitted to the FIR truncation floor, the
    nonlinear ones are limited by the linear model but improve over the passes."""
    nee_db = {k: 10 * np.log10(v[0].nee_history[:, 0]) for k, v in bench_fits.items()}
    assert nee_db["linear"][-1] < -60
    for name in ("piecewise_linear", "mild_cubic", "harsh_cubic"):
        curve = nee_db[name]
        assert -30 < curve[-1] < -5, name
        assert curve[-1] <= curve[0] + 0.5, name


def test_the_harsher_the_spring_the_worse_the_best_linear_model(bench_fits, identification_drive):
    ls_db = [
        10
        * np.log10(bench_fits[name][1].nee(identification_drive, make().run(identification_drive)))[
            0
        ]
        for name, make in BENCHES.items()
    ]
    assert ls_db == sorted(ls_db)  # linear < piecewise < mild < harsh
    assert ls_db[0] < -65


def test_least_squares_is_the_best_fir_on_its_own_record(bench_fits, identification_drive):
    for name, (lms_model, ls_model) in bench_fits.items():
        y = BENCHES[name]().run(identification_drive)
        assert ls_model.nee(identification_drive, y)[0] <= lms_model.nee(identification_drive, y)[0]


def test_pass_by_pass_with_progress_gives_the_same_taps():
    import io as _io
    import sys

    import dfid.progress

    rng = np.random.default_rng(4)
    u = rng.standard_normal((3000, 2))
    truth = rng.standard_normal((1, 2, 20))
    y = dfid.FirModel(truth, 100.0).simulate(u)
    whole = ident.lms(u, y, 20, fs=100.0, passes=4, safety=0.3)
    shown = _io.StringIO()
    shown.isatty = lambda: True
    old = sys.stderr
    sys.stderr = shown
    try:
        stepped = ident.lms(u, y, 20, fs=100.0, passes=4, safety=0.3, progress=True)
    finally:
        sys.stderr = old
    assert np.array_equal(whole.taps, stepped.taps)
    assert np.array_equal(whole.nee_history, stepped.nee_history)
    assert np.array_equal(whole.prior_nee_history, stepped.prior_nee_history)
    assert "LMS pass 4/4" in shown.getvalue()
    # A warm start continues where a model left off.
    more = ident.lms(u, y, 20, fs=100.0, passes=2, safety=0.3, initial=whole)
    assert np.array_equal(more.taps, ident.lms(u, y, 20, fs=100.0, passes=6, safety=0.3).taps)
    with pytest.raises(dfid.ShapeError, match="initial"):
        ident.lms(u, y, 10, fs=100.0, initial=whole)
    assert dfid.progress.ProgressBar(3, enabled=False).enabled is False


def _thesis_drive(seed: int) -> np.ndarray:
    """The thesis's identification drive: white-pink force about -3.5 kN (1.7 kN RMS),
    tapered in from zero."""
    x = signals.white_pink_noise(25.0, FS, rms=1700.0, seed=seed) - 3500.0
    return signals.taper(x, FS, 0.5)


@pytest.mark.slow
@pytest.mark.parametrize("name", benches.SPRING)
def test_the_default_fits_the_thesis_drive_as_well_as_the_thesis_plain_lms(name):
    # Issue 26: an absolute regularizer of 1e-12 let the taper's first samples throw the
    # weights; the default must match plain LMS at 0.1 of the eq 2.28 bound on a held-out
    # drive, with the same passes, on every bench.
    rig = BENCHES[name]()
    drive, held = _thesis_drive(1), _thesis_drive(2)
    y, y_held = rig.run(drive), rig.run(held)
    for passes in (1, 5, 20):
        default = ident.lms(drive, y, 1000, fs=FS, passes=passes, score_passes=False)
        plain = ident.lms(
            drive, y, 1000, fs=FS, passes=passes, safety=0.1, normalized=False, score_passes=False
        )
        assert default.nee(held, y_held)[0] <= plain.nee(held, y_held)[0] * 10**0.1, passes


def test_a_noisy_tapered_drive_with_an_offset_does_not_throw_the_weights():
    # The README's rig script: the mild cubic at 20 dB SNR, a drive about -5 kN tapered from
    # zero. The textbook regularizer left the model at +39.8 dB on the service target.
    rig = benches.mild_cubic().with_noise(20.0, seed=0)
    drive = signals.taper(signals.white_pink_noise(25.0, FS, rms=3000.0, seed=1) - 5000.0, FS, 0.5)
    y = rig.run(drive)
    target, truth = benches.service_target(rig, return_drive=True)
    absolute = 1e-12 / (1000 * np.mean(drive**2))  # the old regularizer, 1e-12 N²
    textbook = ident.lms(drive, y, 1000, fs=FS, passes=20, eps=absolute, check=False)
    assert 10 * np.log10(textbook.nee(truth, target)[0]) > 10  # the defect, still there
    with pytest.warns(ident.LmsFitWarning, match="least-squares"):
        ident.lms(drive, y, 1000, fs=FS, passes=20, eps=absolute)
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error", ident.LmsFitWarning)
        model = ident.lms(drive, y, 1000, fs=FS, passes=20)
    exact = ident.lstsq(drive, y, 1000, fs=FS, ridge=1e-9)
    lms_db = 10 * np.log10(model.nee(truth, target)[0])
    assert lms_db < -8
    assert lms_db < 10 * np.log10(exact.nee(truth, target)[0]) + 6


def test_the_normalized_step_is_invariant_to_the_drive_s_scale():
    # The regularizer is relative to the drive's window energy: a drive in kN or in N, or
    # tapered in from zero, takes the same steps (an absolute one made a 1e-6-scaled drive
    # plain LMS at a huge step).
    rng = np.random.default_rng(8)
    truth = FirModel(random_fir(rng, 2, 1, 40), FS)
    x = signals.taper(rng.standard_normal((5000, 1)) + 2.0, FS, 0.5)
    y = truth.simulate(x) + 1e-3 * rng.standard_normal((5000, 2))
    a = ident.lms(x, y, 40, fs=FS, passes=2)
    for c in (1e-6, 1e3):
        b = ident.lms(c * x, y, 40, fs=FS, passes=2)
        np.testing.assert_allclose(b.taps * c, a.taps, rtol=1e-9, atol=1e-12 * np.abs(a.taps).max())
