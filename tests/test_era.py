from __future__ import annotations

import control
import numpy as np
import pytest

import dfid
from dfid import ParameterError, ShapeError, benches, ident

from conftest import FS


@pytest.fixture(scope="module")
def plant():
    p = benches.random_mimo(2, 2, 4, seed=5, pole_radius=(0.5, 0.8)).plant
    return dfid.StateSpace(p.A, p.B, p.C, p.D, FS)


def _sorted(z):
    return np.sort_complex(np.round(z, 12))


def test_matches_python_control_on_the_same_markov_parameters(plant):
    markov = plant.markov(60)
    ours = ident.era(markov, fs=FS, order=4, rows=8, cols=8)
    # python-control scales B by dt when given a float: pass dt=True, attach fs ourselves.
    theirs, sv = control.eigensys_realization(markov, 4, m=8, n=8, dt=True)
    np.testing.assert_allclose(_sorted(ours.poles), _sorted(np.linalg.eigvals(theirs.A)), atol=1e-9)
    np.testing.assert_allclose(ours.singular_values[:4], sv[:4], rtol=1e-9)
    f = np.linspace(0, 400, 50)
    z = np.exp(2j * np.pi * f / FS)
    H_theirs = np.stack([theirs(zi) for zi in z])
    np.testing.assert_allclose(ours.frf(f), H_theirs, rtol=1e-8, atol=1e-10)


def test_recovers_the_true_poles_and_frf(plant):
    model = ident.era(plant.markov(80), fs=FS, tol=1e-8)
    assert model.order == 4
    np.testing.assert_allclose(_sorted(model.poles), _sorted(plant.poles), atol=1e-9)
    f = np.linspace(0, 500, 40)
    np.testing.assert_allclose(model.frf(f), plant.frf(f), rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(model.markov(80), plant.markov(80), atol=1e-10)


def test_realizes_an_identified_fir_model(identification_drive):
    rig = benches.linear()
    fir = ident.lstsq(identification_drive, rig.run(identification_drive), 1000, fs=FS)
    model = ident.era(fir, order=2)
    s = np.log(model.poles) * FS
    # The linear bench: ω_n = sqrt(k/m) = 18.03 rad/s, ζ = b / (2 sqrt(k m)) = 0.416.
    np.testing.assert_allclose(np.abs(s), np.sqrt(6.5e4 / 200), rtol=1e-3)
    np.testing.assert_allclose(-s.real / np.abs(s), 3e3 / (2 * np.sqrt(6.5e4 * 200)), rtol=1e-3)
    plant = model.to_plant()
    y = plant.simulate(identification_drive)
    assert y.shape == (25_000, 1)


def test_checks_its_arguments(plant):
    markov = plant.markov(20)
    with pytest.raises(ParameterError, match="rows"):
        ident.era(markov, fs=FS, rows=15, cols=15)
    with pytest.raises(ParameterError):
        ident.era(markov, fs=FS, order=0)
    with pytest.raises(ParameterError, match="fs"):
        ident.era(markov)
    with pytest.raises(ShapeError):
        ident.era(markov[:, :, :2], fs=FS)


@pytest.mark.slow
def test_ctrl_c_interrupts_a_large_realization_at_once():
    """The SVD is one compiled call that cannot poll: it runs beside the main thread, which
    takes the KeyboardInterrupt (it took the whole SVD, 17 s at the size found, before)."""
    import os
    import signal
    import threading
    import time

    rng = np.random.default_rng(0)
    h = rng.standard_normal((2, 2, 1500)) * np.exp(-np.arange(1500) / 300)
    start = time.perf_counter()
    ident.era(h, fs=1000.0, rows=700, cols=700, order=10)
    whole = time.perf_counter() - start
    # Python's own Ctrl-C handler, whatever an earlier test left installed.
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        threading.Timer(0.1, lambda: os.kill(os.getpid(), signal.SIGINT)).start()
        start = time.perf_counter()
        with pytest.raises(KeyboardInterrupt):
            ident.era(h, fs=1000.0, rows=700, cols=700, order=10)
        assert time.perf_counter() - start < 0.1 + 0.5 * whole
    finally:
        signal.signal(signal.SIGINT, previous)
    assert ident.era(h[:, :, :200], fs=1000.0, order=4).order == 4  # still usable after
