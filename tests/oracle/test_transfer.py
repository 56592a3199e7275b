from __future__ import annotations

import numpy as np
import pytest

import dfid
from dfid import FirModel, ParameterError, benches, ident
from dfid.ident import fit_tf
from dfid.inverse import zmetc_inverse
from dfid.models import TransferFunction

from conftest import FS


def test_fit_recovers_a_known_non_minimum_phase_system():
    truth = TransferFunction(np.array([0.2, -0.5]), np.array([1.0, -1.2, 0.5]), FS)
    model = FirModel(truth.impulse(400)[None, None, :], FS)
    tf = fit_tf(model, 1, 2)
    np.testing.assert_allclose(np.sort(np.abs(tf.zeros)), [2.5], rtol=1e-6)
    np.testing.assert_allclose(np.sort_complex(tf.poles), np.sort_complex(truth.poles), atol=1e-6)
    f = np.linspace(0, 500, 64)
    np.testing.assert_allclose(tf.frf(f), truth.frf(f), rtol=1e-6, atol=1e-9)


def test_zmetc_inverse_has_zero_magnitude_error():
    truth = TransferFunction(np.array([0.2, -0.5, 0.1]), np.array([1.0, -1.2, 0.5]), FS)
    inv, delay = zmetc_inverse(truth, 2000)
    assert delay == 1  # one zero outside the unit circle
    f = np.linspace(1, 450, 200)
    np.testing.assert_allclose(np.abs(truth.frf(f) * inv.frf(f)[:, 0, 0]), 1.0, rtol=1e-6)
    assert np.abs(inv.taps[0, 0, -50:]).max() < 1e-9  # stable: the inverse has decayed


def test_zmetc_first_step_on_the_benches_has_the_structure_of_table_3_4(identification_drive):
    """Table 3.4: the ZMETC inverse's first drive estimate is good on the linear bench and
    poor on the nonlinear ones (30 / 21 / 11 / 8 dB in the thesis)."""
    nee = {}
    for name in ("linear", "mild_cubic"):
        rig = getattr(benches, name)()
        frf = ident.h1(identification_drive, rig.run(identification_drive), FS, nperseg=4096)
        tf = fit_tf(frf, 2, 2, fmax=100.0)
        assert np.abs(tf.zeros).max() > 1  # a non-minimum-phase zero, as in Fig 3.9
        inv, delay = zmetc_inverse(tf, 3000)
        target = benches.service_target(rig)
        r = dfid.replicate(rig, target, dfid.TimeILC(inv, delay, gain=1.0), iterations=2)
        nee[name] = r.nee_db[1, 0]
    assert nee["linear"] < -25
    assert -20 < nee["mild_cubic"] < -3


def test_an_over_ordered_fit_drops_the_pole_zero_pair_its_data_cannot_resolve(
    identification_drive,
):
    # The thesis's 3/3 fit of the linear bench left a pole at 0.99999 beside a zero at
    # 0.99997: the DC gain came out 2.7x too high and the first ZMETC drive at -1 dB.
    rig = benches.linear()
    frf = ident.h1(identification_drive, rig.run(identification_drive), FS, nperseg=4096)
    tf = fit_tf(frf, 3, 3)
    assert tf.a.size == 3 and tf.b.size == 3  # one pair cancelled
    np.testing.assert_allclose(np.sum(tf.b) / np.sum(tf.a), 1 / 6.5e4, rtol=0.02)
    inv, delay = zmetc_inverse(tf, 3000)
    target = benches.service_target(rig)
    r = dfid.replicate(rig, target, dfid.TimeILC(inv, delay, gain=1.0), iterations=2)
    assert r.nee_db[1, 0] < -38  # Table 3.5's first step: a good inverse


def test_a_resolved_pair_is_kept():
    # A notch: zeros and poles at the same angle, radii 0.98 and 0.9, well resolved.
    zeros, poles = 0.98 * np.exp([0.3j, -0.3j]), 0.9 * np.exp([0.3j, -0.3j])
    truth = TransferFunction(np.real(np.poly(zeros)), np.real(np.poly(poles)), FS)
    tf = fit_tf(FirModel(truth.impulse(400)[None, None, :], FS), 2, 2)
    assert tf.a.size == 3
    np.testing.assert_allclose(np.sort_complex(tf.zeros), np.sort_complex(zeros), atol=1e-6)


def test_zmetc_counts_a_pure_delay_in_its_delay():
    truth = TransferFunction(np.array([0.0, 0.2, -0.5, 0.1]), np.array([1.0, -1.2, 0.5]), FS)
    inv, delay = zmetc_inverse(truth, 2000)
    cascade = np.convolve(truth.impulse(2000), inv.taps[0, 0])
    assert delay == 2 == int(np.argmax(np.abs(cascade)))  # one NMP zero + one sample of delay


def test_bad_arguments():
    model = FirModel(np.ones((2, 1, 5)), FS)
    with pytest.raises(dfid.ShapeError):
        fit_tf(model, 1, 1)
    with pytest.raises(ParameterError):
        fit_tf(FirModel(np.ones((1, 1, 5)), FS), 1, 1, fmax=0.0001)
    with pytest.raises(ParameterError):
        fit_tf("frf", 1, 1)
