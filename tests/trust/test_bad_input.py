"""Every public entry point refuses bad input with a specific exception naming the argument,
and accepts lists, ints, float32 and non-contiguous arrays."""

from __future__ import annotations

import numpy as np
import pytest

import dfid
from dfid import (
    FirModel,
    NonFiniteError,
    ParameterError,
    Plant,
    ShapeError,
    benches,
    ident,
    methods,
    metrics,
    signals,
)
from dfid.daq import AcousticRoom

RNG = np.random.default_rng(0)
U = RNG.standard_normal((300, 1))
Y = np.convolve(U[:, 0], [0.0, 1.0, 0.5])[:300, None]
NAN = U.copy()
NAN[7, 0] = np.nan
INF = U.copy()
INF[3, 0] = np.inf
MODEL = FirModel(np.ones((1, 1, 3)), 1.0)
A, B, C = [[0.0, 1.0], [-4.0, -0.4]], [[0.0], [1.0]], [[1.0, 0.0]]

CASES = [
    # (entry point, exception, message fragment)
    (lambda: ident.lms(NAN, Y, 4, fs=1.0), NonFiniteError, "drive"),
    (lambda: ident.lms(U, INF, 4, fs=1.0), NonFiniteError, "response"),
    (lambda: ident.lms(U, Y[:200], 4, fs=1.0), ShapeError, "samples"),
    (lambda: ident.lms(U[None], Y, 4, fs=1.0), ShapeError, "drive"),
    (lambda: ident.lms(np.zeros((0, 1)), Y, 4, fs=1.0), ShapeError, "empty"),
    (lambda: ident.lms(U, Y, 0, fs=1.0), ParameterError, "taps"),
    (lambda: ident.lms(U, Y, 4.5, fs=1.0), ParameterError, "taps"),
    (lambda: ident.lms(U, Y, 4, fs=1.0, mu=0.0), ParameterError, "mu"),
    (lambda: ident.lms(U, Y, 4, fs=1.0, mu=-1e-3), ParameterError, "mu"),
    (lambda: ident.lms(U, Y, 4, fs=1.0, passes=0), ParameterError, "passes"),
    (lambda: ident.lms(U, Y, 4, fs=0.0), ParameterError, "fs"),
    (lambda: ident.lms(U, Y, 4, fs=1.0, safety=2.0), ParameterError, "safety"),
    (lambda: ident.lms(np.zeros((300, 1)), Y, 4, fs=1.0), ParameterError, "zeros"),
    (lambda: ident.lms(U.astype(complex), Y, 4, fs=1.0), ShapeError, "real"),
    (lambda: ident.lstsq(U, NAN, 4, fs=1.0), NonFiniteError, "response"),
    (lambda: ident.lstsq(U, Y, -2, fs=1.0), ParameterError, "taps"),
    (lambda: ident.lstsq(U, Y, 4, fs=1.0, ridge=-1.0), ParameterError, "ridge"),
    (lambda: ident.lstsq(U[:3], Y[:3], 4, fs=1.0), ShapeError, "samples"),
    (lambda: ident.h1(NAN, Y, 1.0), NonFiniteError, "drive"),
    (lambda: ident.h1(U, Y[:100], 1.0), ShapeError, "samples"),
    (lambda: ident.h1(U, Y, 1.0, nperseg=1000), ParameterError, "nperseg"),
    (lambda: ident.h1(U, Y, 1.0, nperseg=0), ParameterError, "nperseg"),
    (lambda: ident.era(np.full((1, 1, 10), np.nan), fs=1.0), NonFiniteError, "markov"),
    (lambda: ident.era(np.ones((1, 10)), fs=1.0), ShapeError, "markov"),
    (lambda: ident.era(np.ones((1, 1, 10)), fs=1.0, order=0), ParameterError, "order"),
    (lambda: FirModel(np.full((1, 1, 3), np.inf), 1.0), NonFiniteError, "taps"),
    (lambda: FirModel(np.ones((1, 1, 3)), -1.0), ParameterError, "fs"),
    (lambda: FirModel(np.ones((1, 1, 3)), 1.0).simulate(NAN), NonFiniteError, "drive"),
    (lambda: FirModel(np.ones((1, 1, 3)), 1.0).frf([np.nan]), NonFiniteError, "freqs"),
    (lambda: Plant.continuous([[1.0, 2.0]], B, C, fs=1.0), ShapeError, "square"),
    (lambda: Plant.continuous(A, [[1.0]], C, fs=1.0), ShapeError, "B"),
    (lambda: Plant.continuous(A, B, [[1.0]], fs=1.0), ShapeError, "C"),
    (lambda: Plant.continuous(A, B, C, [[0.0, 0.0]], fs=1.0), ShapeError, "D"),
    (lambda: Plant.continuous(A, B, C, fs=1.0, substeps=0), ParameterError, "substeps"),
    (lambda: Plant.continuous([[np.nan, 0], [0, 0]], B, C, fs=1.0), NonFiniteError, "A"),
    (lambda: Plant.discrete(A, B, C, fs=0.0), ParameterError, "fs"),
    (lambda: Plant.continuous(A, B, C, fs=10.0).simulate(NAN), NonFiniteError, "drive"),
    (lambda: Plant.continuous(A, B, C, fs=10.0).simulate(np.ones((5, 2))), ShapeError, "channel"),
    (lambda: Plant.continuous(A, B, C, fs=10.0).step([1.0, 2.0]), ShapeError, "u"),
    (lambda: benches.linear().run(np.ones((10, 2))), ShapeError, "1 were expected"),
    (lambda: benches.linear().run(INF), NonFiniteError, "drive"),
    (lambda: benches.random_mimo(0, 2, 4), ParameterError, "n_outputs"),
    (lambda: benches.random_mimo(2, 2, 4, pole_radius=(0.5, 1.2)), ParameterError, "pole_radius"),
    (lambda: benches.service_target(benches.quarter_car()), ParameterError, "SISO"),
    (lambda: signals.white_pink_noise(-1.0, 1000.0), ParameterError, "seconds"),
    (lambda: signals.white_pink_noise(1.0, 1000.0, f1=10.0, f2=5.0), ParameterError, "f1"),
    (lambda: signals.white_pink_noise(1.0, 1000.0, rms=0.0), ParameterError, "rms"),
    (lambda: signals.white_pink_noise(1.0, np.nan), NonFiniteError, "fs"),
    (lambda: signals.iso8608_road(1.0, 100.0, speed=0.0), ParameterError, "speed"),
    (lambda: signals.taper(NAN, 100.0, 0.1), NonFiniteError, "signal"),
    (lambda: metrics.nee(NAN, U), NonFiniteError, "error"),
    (lambda: metrics.nee(U, Y[:10]), ShapeError, "samples"),
    (lambda: AcousticRoom(speakers=1), ParameterError, "speakers must be a sequence"),
    (lambda: methods.PTFxLMS(MODEL, safety=1.5), ParameterError, "safety"),
    (lambda: methods.PTFxLMS(MODEL, safety=0.0), ParameterError, "safety"),
    (lambda: methods.PTFxLMS(MODEL, step="eq61"), ParameterError, "step"),
    (lambda: methods.PTFxLMS(MODEL, band="wide"), ParameterError, "band must be"),
    (lambda: methods.PTFxLMS(MODEL, band=-3.0), ParameterError, "band"),
    (lambda: methods.EBPTFxLMS(MODEL, safety=2.0), ParameterError, "safety"),
    (lambda: methods.TimeILC(MODEL, 3, gain=1.5), ParameterError, "gain"),
    (lambda: methods.TimeILC(MODEL, 1.5), ParameterError, "delay must be a whole number"),
    (lambda: methods.TimeILC(MODEL, float("nan")), ParameterError, "delay"),
    (lambda: methods.TimeILC(MODEL, -1), ParameterError, "delay must be at least 0"),
    (lambda: methods.FreqILC(MODEL, first_gain=2.0), ParameterError, "first_gain"),
    (lambda: methods.NewtonILC(MODEL, alpha=1.5), ParameterError, "alpha"),
    (lambda: methods.build("newtn", MODEL), ParameterError, "unknown method"),
    (lambda: methods.build("pt", MODEL, saftey=0.5), ParameterError, "saftey"),
    # Found by tools/bad_inputs.py (each raised numpy's, Python's or Rust's own error).
    (lambda: signals.white_pink_noise(1.0, 100.0, seed=-1), ParameterError, "seed"),
    (lambda: signals.white_pink_noise(1.0, 100.0, seed="x"), ParameterError, "seed"),
    (lambda: benches.linear().with_noise("x"), ParameterError, "snr_db"),
    (lambda: dfid.DriveLimits(min="x"), ParameterError, "min must be a number"),
    (lambda: dfid.DriveLimits(max=1.0).clip(U, None), ParameterError, "fs"),
    (lambda: ident.fit_tf(MODEL, float("nan"), 2), ParameterError, "zeros"),
    (lambda: dfid.inverse.lstsq_inverse(None, 8, 2), ParameterError, "FirModel"),
    (lambda: dfid.inverse.lstsq_inverse(MODEL, 8, float("inf")), ParameterError, "delay"),
    (lambda: dfid.inverse.fxlms_inverse(MODEL, 8, 2, 0 * U), ParameterError, "all zeros"),
    (lambda: dfid.inverse.zmetc_inverse("x", 8), ParameterError, "TransferFunction"),
    (lambda: ident.lms(U, Y, 4, fs=1.0, passes=10**12), ParameterError, "GiB"),
    (lambda: metrics.srs(U, 1e12, [5.0]), ParameterError, "free period"),
    (lambda: metrics.srs(U, 100.0, "x"), ParameterError, "freqs"),
    (lambda: metrics.srs(U, 100.0, [5.0 + 1j]), ParameterError, "freqs"),
    (lambda: benches.lap_target(None), ParameterError, "Rig"),
    (lambda: dfid.replicate(None, Y, methods.NewtonILC(MODEL)), ParameterError, "Rig"),
    (lambda: dfid.replicate(benches.linear(), U, None), ParameterError, "method"),
    (
        lambda: dfid.replicate(benches.linear(), 0 * U, methods.NewtonILC(MODEL)),
        ParameterError,
        "all zeros",
    ),
    # Issue 27's bad-input matrix: silent accepts and generic errors before.
    (lambda: signals.chirp(1.0, 100.0, 1.0, 10.0, amplitude=np.nan), ParameterError, "finite"),
    (
        lambda: signals.iso8608_road(10.0, 100.0, speed=20.0, n_min=5.0, n_max=0.1),
        ParameterError,
        "below n_max",
    ),
    (lambda: methods.FreqILC(MODEL, coherence_min=2), ParameterError, "coherence_min"),
    (lambda: methods.PTFxLMS(MODEL, fos=0), ParameterError, "fos"),
    (lambda: methods.PTFxLMS(MODEL, mu="x"), ParameterError, "mu must be a number"),
    (
        lambda: dfid.replicate(dfid.ModelRig(MODEL), U, methods.PTFxLMS(MODEL, mu=[1e-3, 2e-3]), 2),
        ParameterError,
        "mu has shape",
    ),
    (lambda: ident.h1([], [], 1.0), ShapeError, "empty"),
    (lambda: ident.era(MODEL, order=2**64), ParameterError, "rank"),
    (lambda: dfid.io.write("x.csv", U), ParameterError, "TimeHistory"),
]


@pytest.mark.parametrize("call,exc,fragment", CASES, ids=[f"case{i}" for i in range(len(CASES))])
def test_bad_input_raises_a_specific_error(call, exc, fragment):
    with pytest.raises(exc, match=fragment):
        call()


def test_exceptions_subclass_the_builtins_callers_catch():
    with pytest.raises(ValueError):
        ident.lms(U, Y, 0, fs=1.0)
    with pytest.raises(ArithmeticError):
        ident.lms(U, Y, 4, fs=1.0, mu=1e3)


def test_lists_ints_float32_and_strided_arrays_are_accepted():
    drive_list = [float(v) for v in U[:, 0]]
    a = ident.lstsq(drive_list, Y[:, 0].tolist(), 3, fs=1)
    b = ident.lstsq(U.astype(np.float32).astype(np.float64), Y, 3, fs=1.0)
    wide = np.zeros((300, 3))
    wide[:, 1] = U[:, 0]
    c = ident.lstsq(wide[:, 1], Y, 3, fs=1.0)  # a non-contiguous column
    np.testing.assert_allclose(a.taps, b.taps, atol=1e-6)  # float32 rounding of the drive
    np.testing.assert_allclose(a.taps, c.taps)
    ints = ident.lms(np.arange(300) % 7 - 3, Y, 3, fs=1)
    assert ints.taps.dtype == np.float64
    f32 = ident.lms(U.astype(np.float32), Y.astype(np.float32), 3, fs=1.0)
    assert np.isfinite(f32.taps).all()


def test_sizes_beyond_the_machine_are_refused_before_allocating():
    import dfid
    from dfid import ident, inverse

    rng = np.random.default_rng(0)
    u = rng.standard_normal((1_000_000, 2))
    model = dfid.FirModel(rng.standard_normal((2, 2, 8)), 1000.0)
    cases = [
        lambda: ident.lms(u[:1000], u[:1000], 10**12, fs=100),
        lambda: ident.lstsq(u, u, 1_000_000, fs=1e3),  # a (2 000 000)² normal matrix: 32 TB
        lambda: ident.era(np.ones((2, 2, 10)), fs=1.0, rows=10**6, cols=10**6),
        lambda: inverse.fxlms_inverse(model, 10**12, 8, u[:1000]),
        lambda: inverse.lstsq_inverse(model, 10**7, 8),
    ]
    for case in cases:
        with pytest.raises(dfid.ParameterError, match="GiB, more than this machine"):
            case()


def test_the_bad_inputs_found_by_fuzzing_get_specific_errors(tmp_path):
    import dfid
    from dfid import benches, io, metrics

    rig = benches.linear()
    step = np.zeros((100, 1))
    step[50:] = 1.0
    model = dfid.FirModel(np.ones((1, 1, 4)) * 1e-5, 1000.0)
    target = benches.service_target(rig)[:2000]
    with pytest.raises(dfid.ParameterError, match="fs"):
        dfid.DriveLimits(max_rate=10).check(step, fs=0)
    with pytest.raises(dfid.ShapeError, match="samples"):
        metrics.rms_ratio_db(np.ones((10, 1)), np.ones((12, 1)))
    with pytest.raises(dfid.ShapeError, match="samples"):
        metrics.pseudo_damage_ratio(np.ones((10, 1)), np.ones((12, 1)))
    with pytest.raises(dfid.ParameterError, match="slices is empty"):
        dfid.replicate(rig, target, dfid.NewtonILC(model), 2, slices=[])
    with pytest.raises(dfid.ParameterError, match="tol_db"):
        dfid.replicate(rig, target, dfid.NewtonILC(model), 2, tol_db=float("nan"))
    with pytest.raises(dfid.ParameterError, match="snr_db"):
        rig.with_noise(float("nan"))
    assert benches.random_mimo(4, 4, 2).n_outputs == 4  # more channels than states
    with pytest.raises(dfid.ParameterError, match="Latin-1"):
        io.write(tmp_path / "x.drv", io.TimeHistory(step, 1000.0, ("Kraft Δ",), ("N",)))

    class Wild:
        """A method whose proposal overflows: nothing may be played."""

        name, history = "wild", []

        def start(self, target, fs, mask):
            pass

        def update(self, drive, response, error):
            return np.full_like(drive, 4e157)

        def relax(self, factor):
            pass

    with pytest.raises(dfid.DivergenceError, match="unbounded energy"):
        dfid.replicate(rig, target, Wild(), 3)


@pytest.mark.parametrize("name", sorted(dfid.methods.METHODS))
def test_a_model_of_zeros_is_refused_by_every_method(name):
    """A silent identification record gives a zero model: LinAlgError and ZeroDivisionError
    came out of Newton and the pulse-train methods at their first update."""
    zero = dfid.FirModel(np.zeros((1, 1, 64)), 1000.0)
    with pytest.raises(dfid.ParameterError, match="zero"):
        dfid.methods.build(name, zero)


def test_response_limits_of_the_wrong_length_are_refused_before_the_rig_plays():
    class Spy(dfid.ModelRig):
        def run(self, drive):
            raise AssertionError("the rig was played")

    limits = dfid.ResponseLimits(abort_peak=[1.0, 2.0])
    with pytest.raises(ShapeError, match="abort_peak has 2 values but the response has 1"):
        dfid.replicate(Spy(MODEL), Y, methods.NewtonILC(MODEL), 2, response_limits=limits)
