from __future__ import annotations

import numpy as np
import pytest

import dfid
from dfid import FirModel, ParameterError, ShapeError, benches, ident, inverse

from conftest import FS, random_fir


@pytest.fixture(scope="module")
def benches_and_models(identification_drive):
    out = {}
    for name in ("linear", "piecewise_linear", "mild_cubic"):
        rig = getattr(benches, name)()
        y = rig.run(identification_drive)
        out[name] = (
            rig,
            ident.lstsq(identification_drive, y, 1000, fs=FS),
            ident.h1(identification_drive, y, FS, nperseg=4096),
            benches.service_target(rig),
        )
    return out


def test_lstsq_inverse_is_a_delayed_identity_for_a_mimo_model():
    p = benches.random_mimo(2, 2, 4, seed=2).plant
    model = FirModel(dfid.StateSpace(p.A, p.B, p.C, p.D, FS).markov(30), FS)
    inv = inverse.lstsq_inverse(model, 90, 30, ridge=0.0)
    c = inverse.cascade(model, inv)
    assert c.shape == (2, 2, 119)
    np.testing.assert_allclose(c[:, :, 30], np.eye(2), atol=1e-6)
    c[:, :, 30] -= np.eye(2)
    assert np.abs(c).max() < 1e-5


def test_fxlms_inverse_of_the_linear_bench_matches_table_3_5(benches_and_models):
    rig, model, _, target = benches_and_models["linear"]
    inv = inverse.fxlms_inverse(model, 3000, 1000, target, passes=10)
    assert inv.taps.shape == (1, 1, 3000)
    value = inverse.cascade(model, inv)[0, 0, 1000]
    # Table 3.5: 0.0144 — the dithered-target inverse only inverts the band up to ~7 Hz.
    assert 0.005 < value < 0.05
    assert inv.nee_history[-1, 0] < inv.nee_history[0, 0]
    ls = inverse.lstsq_inverse(model, 3000, 1000)
    assert inverse.cascade(model, ls)[0, 0, 1000] > 0.5


@pytest.mark.slow
@pytest.mark.parametrize("name", ["linear", "piecewise_linear", "mild_cubic"])
def test_case_study_1_time_ilc_reaches_minus_50_db(benches_and_models, name):
    rig, model, _, target = benches_and_models[name]
    taps, delay = (3000, 1000) if name != "mild_cubic" else (5000, 2000)
    inv = inverse.lstsq_inverse(model, taps, delay)
    r = dfid.replicate(rig, target, dfid.TimeILC(inv, delay, gain=0.2), iterations=101)
    assert r.nee_db[r.accepted].min() <= -50


def test_frequency_ilc_converges_monotonically(benches_and_models):
    rig, model, frf, target = benches_and_models["linear"]
    r = dfid.replicate(rig, target, dfid.FreqILC(frf, gain=0.5), iterations=20)
    assert not r.relaxations
    assert np.all(np.diff(r.nee_db[:, 0]) < 0)
    assert r.nee_db[-1, 0] < -35


def test_frequency_ilc_limits_the_band_to_coherent_lines():
    rng = np.random.default_rng(1)
    truth = FirModel(random_fir(rng, 1, 1, 16), FS)
    x = rng.standard_normal((2**14, 1))
    y = truth.simulate(x)
    y[:, 0] += np.convolve(rng.standard_normal(2**14), np.ones(5) / 5, "same") * 3 * y.std()
    frf = ident.h1(x, y, FS, nperseg=512)
    ilc = dfid.FreqILC(frf, coherence_min=0.75)
    ilc.start(np.zeros((4000, 1)), FS)
    assert 0 < ilc.lines.sum() < ilc.lines.size
    e = rng.standard_normal((4000, 1))
    step = ilc.update(np.zeros((4000, 1)), None, e)
    spectrum = np.abs(np.fft.rfft(step[:, 0]))
    assert spectrum[~ilc.lines].max() < 1e-9 * spectrum.max()


def test_ilc_arguments_are_checked(benches_and_models):
    _, model, _, _ = benches_and_models["linear"]
    with pytest.raises(ParameterError):
        dfid.TimeILC(model, -1)
    with pytest.raises(ParameterError):
        dfid.FreqILC("not an frf")
    with pytest.raises(ShapeError):
        inverse.cascade(model, FirModel(np.ones((2, 1, 3)), FS))
    with pytest.raises(ParameterError, match="delay"):
        inverse.lstsq_inverse(model, 10, 5000)
