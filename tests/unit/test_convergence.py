"""The ILC convergence analysis (thesis eqs 2.43-2.49) predicts the measured convergence of
frequency ILC on a linear rig, line by line."""

from __future__ import annotations

import numpy as np
import pytest

import dfid
from dfid import ShapeError, benches, convergence


@pytest.fixture(scope="module")
def linear():
    rig = benches.linear()
    impulse = np.zeros((6000, 1))
    impulse[0] = 1.0
    plant = dfid.FirModel(rig.run(impulse).T[None], rig.fs)  # the rig's own response
    target = benches.service_target(rig)[:10_000]
    return rig, plant, dfid.signals.taper(target - target[0], rig.fs, 0.5)


# The delayed models trip replicate's lag guard, which is right: here the lag is the point.
@pytest.mark.filterwarnings("ignore::dfid.replicate.LagWarning")
@pytest.mark.parametrize(
    "scale,delay,mu", [(0.6, 0, 0.5), (0.6, 0, 1.0), (0.8, 2, 1.0), (1.3, 1, 0.7)]
)
def test_the_predicted_nee_is_the_measured_one(linear, scale, delay, mu):
    rig, plant, target = linear
    taps = np.concatenate([np.zeros((1, 1, delay)), scale * plant.taps[:, :, : 6000 - delay]], 2)
    model = dfid.FirModel(taps, rig.fs)
    ilc = dfid.FreqILC(model, gain=mu, rule="truncate", coherence_min=0.0)
    measured = dfid.replicate(rig, target, ilc, 6, relax=False).nee_db[:, 0]
    freqs = np.fft.rfftfreq(target.shape[0], 1 / rig.fs)
    c = convergence.ilc_contraction(plant, model, freqs, gain=mu, inverse=ilc.pinv)
    predicted = c.predict_nee_db(target, 5)[:, 0]
    np.testing.assert_allclose(measured, predicted, atol=0.3)
    # With the model's plain pseudo-inverse (what FreqILC's truncation keeps here) too.
    plain = convergence.ilc_contraction(plant, model, freqs, gain=mu)
    np.testing.assert_allclose(plain.predict_nee_db(target, 5)[:, 0], predicted, atol=0.01)


def test_eq_2_49s_circle_is_eq_2_47_for_one_channel(linear):
    rig, plant, _ = linear
    freqs = np.fft.rfftfreq(4096, 1 / rig.fs)
    taps = np.concatenate([np.zeros((1, 1, 2)), 0.8 * plant.taps[:, :, :-2]], 2)
    c = convergence.ilc_contraction(plant, dfid.FirModel(taps, rig.fs), freqs, gain=1.0)
    np.testing.assert_array_equal(c.in_circle(), c.converges)
    # A two-sample delay error at μ = 1: |1 - 1.25 e^{2jω}| < 1 where cos 2ω > 0.625, i.e.
    # below 71 Hz (and again near Nyquist, where 2ω wraps).
    assert c.converges[freqs < 70].all()
    assert not c.converges[(freqs > 72) & (freqs < 428)].any()
    exact = convergence.ilc_contraction(plant, plant, freqs, gain=0.5)
    np.testing.assert_allclose(exact.factor, 0.5, atol=1e-9)  # a perfect model: 1 - μ
    np.testing.assert_allclose(exact.uncertainty, 0.0, atol=1e-9)


def test_mimo_contraction_and_arguments():
    rng = np.random.default_rng(0)
    g = dfid.FirModel(rng.standard_normal((2, 2, 8)), 1000.0)
    freqs = np.fft.rfftfreq(256, 1e-3)
    c = convergence.ilc_contraction(g, g, freqs, gain=0.3)
    np.testing.assert_allclose(c.factor, 0.7, atol=1e-9)
    with pytest.raises(ShapeError, match="single-output"):
        c.in_circle()
    with pytest.raises(ShapeError, match="plant is"):
        convergence.ilc_contraction(g, dfid.FirModel(g.taps[:1], 1000.0), freqs)
    with pytest.raises(ShapeError, match="DFT lines"):
        c.predict_nee_db(np.zeros((100, 2)), 2)
