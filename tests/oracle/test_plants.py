from __future__ import annotations

import signal
import threading
import time

import numpy as np
import pytest
import scipy.signal

from dfid import Plant, benches, signals
from dfid.plants import FeedbackChannel, Polynomial, Saturation

from conftest import BENCHES, FS, SPRING_LAWS, exact_bench_response


@pytest.fixture(scope="module")
def random_force() -> np.ndarray:
    x = signals.white_pink_noise(5.0, FS, rms=3000.0, seed=3) - 6000.0
    return signals.taper(x, FS, 0.5)


@pytest.mark.parametrize("name", list(BENCHES))
def test_bench_matches_an_exact_integration(name, random_force):
    y = BENCHES[name]().run(random_force)[:, 0]
    ref = exact_bench_response(SPRING_LAWS[name], random_force[:, 0])
    assert ref.min() < -0.05  # the drive reaches the nonlinear range
    assert np.abs(y - ref).max() < 1e-9


def test_linear_bench_equals_the_exact_zoh_discretization(random_force):
    rig = benches.linear()
    p = rig.plant
    Ad, Bd, Cd, Dd, _ = scipy.signal.cont2discrete((p.A, p.B, p.C, p.D), 1 / FS, method="zoh")
    _, y_exact, _ = scipy.signal.dlsim((Ad, Bd, Cd, Dd, 1 / FS), random_force)
    assert np.abs(rig.run(random_force) - y_exact).max() < 1e-12


def test_benches_are_strictly_proper():
    y = benches.linear().run(np.r_[1000.0, np.zeros(9)])
    assert y[0, 0] == 0.0 and y[1, 0] > 0.0


def test_zero_nonlinearity_is_the_linear_plant_bit_for_bit(random_force):
    lin = benches.linear().plant
    zero = FeedbackChannel(Polynomial((0.0, 0.0, 0.0, 0.0)), (1.0, 0.0), (0.0, -1 / 200))
    lure = Plant.lure(lin.A, lin.B, lin.C, channels=[zero], fs=FS, substeps=lin.substeps)
    assert lure.kind == "lure"
    np.testing.assert_array_equal(lure.simulate(random_force), lin.simulate(random_force))


def test_output_injection_and_input_weights():
    lin = benches.linear().plant
    ch = FeedbackChannel(
        Saturation(-1.0, 1.0), (0.0, 0.0), (0.0, 0.0), input_weights=(1.0,), output_injection=(2.0,)
    )
    p = Plant.lure(lin.A, lin.B, lin.C, channels=[ch], fs=FS)
    u = np.array([5.0, -0.5, 0.3])
    y = p.simulate(u)[:, 0]
    lin.reset()
    np.testing.assert_allclose(y - lin.simulate(u)[:, 0], [2.0, -1.0, 0.6], atol=1e-15)


def test_step_matches_simulate_and_reset_returns_to_rest(random_force):
    p = benches.mild_cubic().plant
    p.reset()
    stepped = np.array([p.step(u) for u in random_force[:200]])
    p.reset()
    np.testing.assert_array_equal(stepped, p.simulate(random_force[:200]))
    assert np.any(p.state != 0)
    p.reset()
    np.testing.assert_array_equal(p.state, [0.0, 0.0])


def test_runs_start_from_rest(random_force):
    rig = benches.harsh_cubic()
    np.testing.assert_array_equal(rig.run(random_force), rig.run(random_force))


def test_measurement_noise_has_the_requested_snr(random_force):
    clean = benches.linear().run(random_force)
    noisy = benches.linear().with_noise(20.0, seed=1).run(random_force)
    snr = 10 * np.log10(np.mean(clean**2) / np.mean((noisy - clean) ** 2))
    assert abs(snr - 20.0) < 0.3
    again = benches.linear().with_noise(20.0, seed=1).run(random_force)
    np.testing.assert_array_equal(noisy, again)


def test_quarter_car_modes_match_table_6_1():
    rig = benches.quarter_car()
    assert (rig.n_inputs, rig.n_outputs) == (2, 3)
    s = np.log(np.linalg.eigvals(rig.plant.A)) * FS
    s = s[s.imag > 0]
    zeta = -s.real / np.abs(s)
    # The thesis's "5.4 Hz and 68.4 Hz" are rad/s.
    np.testing.assert_allclose(np.sort(np.abs(s)), [5.4, 68.4], atol=0.05)
    np.testing.assert_allclose(np.sort(zeta), [0.234, 0.296], atol=0.002)
    # The acceleration output feels the aero force at once (D term 1/m_s).
    y = rig.run(np.array([[1000.0, 0.0], [0.0, 0.0]]))
    assert y[0, 2] == pytest.approx(1.0) and y[0, 0] == 0.0


def _transmission_zeros(A, B, C, D):
    """Finite zeros of a square plant: generalized eigenvalues of the Rosenbrock pencil."""
    import scipy.linalg

    n = A.shape[0]
    M = np.block([[A, B], [C, D]])
    N = np.block([[np.eye(n), np.zeros_like(B)], [np.zeros_like(C), np.zeros_like(D)]])
    z = scipy.linalg.eigvals(M, N)
    return z[np.isfinite(z)]


@pytest.mark.parametrize("shape", [(2, 2, 4), (3, 2, 5), (2, 3, 6), (1, 1, 3)])
def test_random_mimo_guarantees(shape):
    n, m, order = shape
    for seed in range(5):
        p = benches.random_mimo(n, m, order, seed=seed, pole_radius=(0.3, 0.8)).plant
        assert np.abs(np.linalg.eigvals(p.A)).max() <= 0.8 + 1e-12
        ctrb = np.hstack([np.linalg.matrix_power(p.A, k) @ p.B for k in range(order)])
        assert np.linalg.matrix_rank(ctrb) == order
        s = min(n, m)
        z = _transmission_zeros(p.A, p.B[:, :s], p.C[:s], p.D[:s, :s])
        assert len(z) == order and np.abs(z).max() < 1.0


def test_random_mimo_is_reproducible_and_can_be_nonminimum_phase():
    a = benches.random_mimo(2, 2, 4, seed=3).plant
    b = benches.random_mimo(2, 2, 4, seed=3).plant
    np.testing.assert_array_equal(a.C, b.C)
    worst = max(
        np.abs(
            _transmission_zeros(
                *(lambda p: (p.A, p.B, p.C, p.D))(
                    benches.random_mimo(2, 2, 4, seed=s, minimum_phase=False).plant
                )
            )
        ).max()
        for s in range(10)
    )
    assert worst > 1.0  # without the construction, zeros land outside the circle


@pytest.mark.parametrize("name", list(BENCHES))
def test_service_target_has_the_shape_of_fig_3_4(name):
    rig = BENCHES[name]()
    target, drive = benches.service_target(rig, return_drive=True)
    assert target.shape == (25_000, 1)
    np.testing.assert_array_equal(rig.run(drive), target)  # an exact drive exists
    y = target[:, 0]
    assert y.min() == pytest.approx(-0.10, abs=1e-6)
    # In compression throughout the lap; the only positive values are the release
    # overshoot, well under a millimetre, as the load ends in the last second.
    assert y[:23_900].max() <= 0.0
    assert y.max() < 1e-4
    assert abs(y[0]) == 0.0 and abs(y[-1]) < 1e-5
    f, pxx = scipy.signal.welch(y - y.mean(), FS, nperseg=4096)
    assert pxx[f < 10].sum() / pxx.sum() > 0.99
    assert pxx[(f > 30) & (f < 50)].sum() > 0  # content to ~50 Hz
    other = benches.service_target(rig, seed=1)
    assert not np.allclose(other, target)


def test_ctrl_c_interrupts_a_long_simulation():
    p = benches.harsh_cubic(substeps=64).plant
    u = np.full((1_000_000, 1), -5000.0)
    # Python's own Ctrl-C handler, whatever this process inherited: a job started in the
    # background by a non-interactive shell has SIGINT ignored, and then nothing is raised.
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    main = threading.main_thread().ident
    timer = threading.Timer(0.3, lambda: signal.pthread_kill(main, signal.SIGINT))
    start = time.perf_counter()
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            p.simulate(u)  # about 8 s uninterrupted
    finally:
        timer.join()
        signal.signal(signal.SIGINT, previous)
    assert time.perf_counter() - start < 0.3 + 2.0


def test_simulated_rigs_implement_the_rig_protocol():
    import dfid

    for rig in (benches.linear(), benches.quarter_car(), benches.random_mimo(2, 3, 4, seed=0)):
        assert isinstance(rig, dfid.Rig)
        assert len(rig.input_names) == len(rig.input_units) == rig.n_inputs
        assert len(rig.output_names) == len(rig.output_units) == rig.n_outputs
        y = rig.run(np.zeros((50, rig.n_inputs)))
        assert y.shape == (50, rig.n_outputs) and y.dtype == np.float64
    assert benches.quarter_car().output_units == ("m", "m", "m/s^2")
