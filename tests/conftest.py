from __future__ import annotations

import os
import signal
import subprocess
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from dfid import benches

FS = 1000.0

#: In CI every oracle (scipy's peers, the format libraries, dask, PulseAudio) is installed by
#: the project's own set-up: a test that would skip for want of one fails there instead.
STRICT = bool(os.environ.get("CI"))


def _missing_oracle(report) -> str | None:
    """The reason of a skip for a module that could not be imported, or None."""
    if not report.skipped or not isinstance(report.longrepr, tuple):
        return None
    reason = str(report.longrepr[2])
    return reason if "could not import" in reason else None


def _fail_in_ci(report) -> None:
    reason = _missing_oracle(report)
    if STRICT and reason:
        report.outcome = "failed"
        report.longrepr = f"CI=true: {reason}; the set-up must install it (it would skip here)"


def pytest_configure(config):
    """With DFID_TEST_INSTALLED set (make test-wheel), the suite must test the installed
    package: a dfid imported from this checkout's python/ folder stops the run."""
    if not os.environ.get("DFID_TEST_INSTALLED"):
        return
    import dfid

    source = Path(__file__).resolve().parents[1] / "python"
    where = Path(dfid.__file__).resolve()
    if source in where.parents:
        raise pytest.UsageError(f"DFID_TEST_INSTALLED: dfid was imported from {where}")
    print(f"testing the installed dfid {dfid.__version__} at {where.parent}")


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    _fail_in_ci(outcome.get_result())


@pytest.hookimpl(hookwrapper=True)
def pytest_make_collect_report(collector):
    outcome = yield
    _fail_in_ci(outcome.get_result())


def popen_with_ctrl_c(command: list[str], **kwargs) -> subprocess.Popen:
    """``subprocess.Popen(command)`` whose child takes Ctrl-C as a terminal's job would,
    whatever this process inherited: a job a non-interactive shell started in the background
    (CI's, often) has SIGINT ignored, and its children would ignore the test's SIGINT."""
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        return subprocess.Popen(command, **kwargs)
    finally:
        signal.signal(signal.SIGINT, previous)


#: Spring laws F_s(y) of the four SISO benches (thesis Tables 3.1-3.3), in N for y in m.
SPRING_LAWS = {
    "linear": lambda y: 6.5e4 * y,
    "piecewise_linear": lambda y: 6.5e4 * y + (3e4 * (y + 0.05) if y < -0.05 else 0.0),
    "mild_cubic": lambda y: 1.2e7 * y**3 + 1.2e6 * y**2 + 9.5e4 * y,
    "harsh_cubic": lambda y: 2.5e7 * y**3 + 3e5 * y**2 + 6.5e4 * y,
}


def exact_bench_response(law, drive: np.ndarray, fs: float = FS) -> np.ndarray:
    """m ÿ + b ẏ + F_s(y) = F with F held over each sample, by DOP853 sample by sample;
    y[k] is the displacement at the start of sample k."""
    x = np.zeros(2)
    out = np.empty(len(drive))
    for k, f in enumerate(drive):
        out[k] = x[0]
        sol = solve_ivp(
            lambda _t, z, f=f: [z[1], (f - 3e3 * z[1] - law(z[0])) / 200.0],
            (0.0, 1.0 / fs),
            x,
            method="DOP853",
            rtol=1e-12,
            atol=1e-15,
        )
        x = sol.y[:, -1]
    return out


def random_fir(rng: np.random.Generator, n: int, m: int, q: int) -> np.ndarray:
    """A decaying random FIR bank (N, M, Q)."""
    return rng.standard_normal((n, m, q)) * np.exp(-np.arange(q) / (q / 4))


@pytest.fixture(scope="session")
def identification_drive() -> np.ndarray:
    """25 s white-pink force around a -5 kN preload, as thesis Fig 3.5."""
    return benches.spring_identification_drive(fs=FS)


BENCHES = {name: benches.BENCHES[name].make for name in benches.SPRING}


@pytest.fixture(scope="session")
def pulse_server(tmp_path_factory):
    """A private PulseAudio server with a null sink looped to its monitor (the real-audio
    tests). Skipped where PulseAudio is not installed, except in CI, where it must be."""
    import os

    import audio_server

    missing = audio_server.available()
    if missing:
        if os.environ.get("CI"):
            pytest.fail(missing)
        pytest.skip(missing)
    with audio_server.server(tmp_path_factory.mktemp("pulse")) as env:
        yield env
