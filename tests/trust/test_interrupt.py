"""Ctrl-C stops a long call at once, and leaves no dfid thread computing behind it."""

from __future__ import annotations

import contextlib
import signal
import threading
import time

import numpy as np
import pytest

import dfid
from dfid import threads


@contextlib.contextmanager
def ctrl_c_after(delay: float):
    """SIGINT to the main thread ``delay`` s in; yields a list that gets the time it was sent.
    Python's own handler is installed for the block, whatever an earlier test left."""
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    main = threading.main_thread().ident
    sent: list[float] = []

    def fire() -> None:
        sent.append(time.perf_counter())
        signal.pthread_kill(main, signal.SIGINT)

    timer = threading.Timer(delay, fire)
    timer.start()
    try:
        yield sent
    finally:
        # A block that ended first must fail as itself, not take the SIGINT on the way out
        # (pytest then stops the whole worker).
        timer.cancel()
        timer.join()
        signal.signal(signal.SIGINT, previous)


def _computing() -> list[str]:
    return [t.name for t in threading.enumerate() if t.name.startswith("dfid")]


def _stops_at_once(call, whole: float) -> float:
    """Interrupt ``call`` a third of the way through its ``whole`` time: how long it took
    to stop."""
    with ctrl_c_after(whole / 3) as sent, pytest.raises(KeyboardInterrupt):
        call()
    late = time.perf_counter() - sent[0]
    assert _computing() == []
    return late


def _timed(call) -> float:
    """The faster of two calls: the first also touches its output's pages for the first time."""
    times = []
    for _ in range(2):
        start = time.perf_counter()
        call()
        times.append(time.perf_counter() - start)
    return min(times)


@pytest.mark.slow
def test_a_long_block_filtering_stops_at_once_on_every_core():
    rng = np.random.default_rng(0)
    model = dfid.FirModel(rng.standard_normal((4, 4, 1000)) * 0.01, 1000.0)
    u = rng.standard_normal((20_000_000, 4))
    whole = _timed(lambda: model.simulate(u))
    late = _stops_at_once(lambda: model.simulate(u), whole)
    # Measured here: 10-30 ms, of a 1.3 s filtering; the shares on the other cores used to
    # run to their end (about 1 s).
    print(f"simulate: {whole:.2f} s whole, stopped {late * 1e3:.0f} ms after Ctrl-C")
    assert late < min(0.25, whole / 3)


@pytest.mark.slow
def test_a_long_clip_stops_at_once():
    rng = np.random.default_rng(1)
    u = rng.standard_normal((10_000_000, 2))
    limits = dfid.DriveLimits(min=-1.0, max=1.0, max_rate=500.0)
    whole = _timed(lambda: limits.clip(u, 1000.0))
    late = _stops_at_once(lambda: limits.clip(u, 1000.0), whole)
    print(f"clip: {whole:.2f} s whole, stopped {late * 1e3:.0f} ms after Ctrl-C")
    assert late < min(0.25, whole / 3)


def test_an_interrupted_map_drops_the_tasks_not_started_and_stops_the_rest(monkeypatch):
    monkeypatch.setattr(threads, "cores", lambda: 2)
    started, finished = [], []

    def task(c: int) -> int:
        started.append(c)
        for _ in range(200):
            if threads.stopping():
                return c
            time.sleep(0.01)
        finished.append(c)
        return c

    with ctrl_c_after(0.1), pytest.raises(KeyboardInterrupt):
        threads.map_channels(task, 8)
    assert finished == [] and len(started) <= 3 and _computing() == []
    assert not threads.stopping()  # the main thread never works for a map


@pytest.mark.slow
def test_a_large_least_squares_fit_stops_at_once_and_leaves_no_thread():
    """The 7 x 700-tap normal matrix is factored panel by panel on this thread, polling
    between updates: it used to run in a thread of its own that went on to the end."""
    rng = np.random.default_rng(2)
    x, y = rng.standard_normal((40_000, 7)), rng.standard_normal((40_000, 12))
    fit = lambda: dfid.ident.lstsq(x, y, 700, fs=1000.0, ridge=1e-4)  # noqa: E731
    whole = _timed(fit)
    late = _stops_at_once(fit, whole)
    print(f"lstsq: {whole:.2f} s whole, stopped {late * 1e3:.0f} ms after Ctrl-C")
    assert late < min(0.25, whole / 3)


@pytest.mark.slow
def test_a_large_realization_stops_at_once_and_leaves_nothing_computing(monkeypatch):
    """ERA's SVD is one compiled call that cannot poll; at this size (a 12 x 7 rig's default
    2,400 x 1,400 Hankel matrix) it runs in a child process, killed on Ctrl-C. It used to
    run in a thread that went on for seconds. Ctrl-C comes 0.5 s after the child starts,
    while it computes (the SVD takes seconds), however loaded the machine."""
    from dfid import killable

    children, sent = [], []
    popen = killable.subprocess.Popen
    main = threading.main_thread().ident

    def fire() -> None:
        sent.append(time.perf_counter())
        signal.pthread_kill(main, signal.SIGINT)

    def spawn(*args, **kwargs):
        children.append(popen(*args, **kwargs))
        threading.Timer(0.5, fire).start()
        return children[-1]

    monkeypatch.setattr(killable.subprocess, "Popen", spawn)
    rng = np.random.default_rng(3)
    markov = rng.standard_normal((12, 7, 1000)) * np.exp(-np.arange(1000) / 150)
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        with pytest.raises(KeyboardInterrupt):
            dfid.ident.era(markov, fs=1000.0, order=40)
        late = time.perf_counter() - sent[0]
    finally:
        signal.signal(signal.SIGINT, previous)
    print(f"era: stopped {late * 1e3:.0f} ms after Ctrl-C")
    assert len(children) == 1 and children[0].returncode is not None
    assert children[0].returncode < 0  # killed, not finished
    assert _computing() == []
    assert late < 0.1
    monkeypatch.setattr(killable.subprocess, "Popen", popen)
    assert dfid.ident.era(markov[:2, :2, :200], fs=1000.0, order=4).order == 4
