from __future__ import annotations

import control
import numpy as np
import pytest

import dfid
from dfid import ParameterError, ShapeError, SingularError, benches, ident, killable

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


def test_a_realization_in_a_process_of_its_own_is_the_same_bit_for_bit(plant, monkeypatch):
    """Above ``killable.IN_PROCESS_WORK`` the SVD runs in a child process that Ctrl-C can
    kill; forced here on a small Hankel matrix, it must give what the thread gives."""
    markov = plant.markov(120)
    here = ident.era(markov, fs=FS, rows=40, cols=40, tol=1e-10)
    started = []
    popen = killable.subprocess.Popen
    monkeypatch.setattr(
        killable.subprocess, "Popen", lambda *a, **k: started.append(1) or popen(*a, **k)
    )
    monkeypatch.setattr(killable, "IN_PROCESS_WORK", 0.0)
    apart = ident.era(markov, fs=FS, rows=40, cols=40, tol=1e-10)
    assert started == [1]
    for ours, theirs in zip(
        (here.A, here.B, here.C, here.D, here.singular_values),
        (apart.A, apart.B, apart.C, apart.D, apart.singular_values),
        strict=True,
    ):
        np.testing.assert_array_equal(ours, theirs)
    with pytest.raises(SingularError, match="all zero"):  # the child's error, its own class
        ident.era(np.zeros((2, 2, 60)), fs=FS, rows=20, cols=20)


def test_a_realization_falls_back_to_this_process_when_no_child_can_run(plant, monkeypatch):
    markov = plant.markov(60)
    here = ident.era(markov, fs=FS, order=4, rows=8, cols=8)
    monkeypatch.setattr(killable, "IN_PROCESS_WORK", 0.0)
    monkeypatch.setattr(killable.sys, "executable", "")
    np.testing.assert_array_equal(ident.era(markov, fs=FS, order=4, rows=8, cols=8).A, here.A)

    def cannot(*args, **kwargs):
        raise OSError("fork: resource temporarily unavailable")

    monkeypatch.setattr(killable.subprocess, "Popen", cannot)
    np.testing.assert_array_equal(ident.era(markov, fs=FS, order=4, rows=8, cols=8).A, here.A)


def test_a_child_that_dies_is_an_error_that_says_so(plant, monkeypatch):
    """A child killed from outside (the OOM killer, say) is a DfidError naming the signal,
    not a result or a hang."""
    import signal
    import threading

    popen = killable.subprocess.Popen
    children = []

    def killed_soon(*args, **kwargs):
        child = popen(*args, **kwargs)
        child.send_signal(signal.SIGKILL)
        children.append(child)
        return child

    monkeypatch.setattr(killable.subprocess, "Popen", killed_soon)
    monkeypatch.setattr(killable, "IN_PROCESS_WORK", 0.0)
    try:
        ident.era(plant.markov(60), fs=FS, order=4, rows=8, cols=8)
    except dfid.DfidError as exc:
        assert "killed by signal 9" in str(exc)
    else:  # seen once in CI, not reproduced: say which way the call went
        pytest.fail(
            f"no error: {len(children)} children, return codes "
            f"{[c.returncode for c in children]}, in the main thread: "
            f"{threading.current_thread() is threading.main_thread()}"
        )
