"""dfid's thread decisions: BLAS on one thread inside products, restored after; the cap."""

from __future__ import annotations

import os
import threading
import time

import pytest
from threadpoolctl import threadpool_info

from dfid import threads


def blas_threads() -> set[int]:
    return {p["num_threads"] for p in threadpool_info() if p["user_api"] == "blas"}


def test_blas_runs_on_one_thread_inside_and_is_restored(monkeypatch):
    before = blas_threads()
    with threads.blas_limit():
        assert blas_threads() == {1}
    assert blas_threads() == before


def test_a_failing_block_waits_for_its_job_before_the_error_goes_on(monkeypatch):
    monkeypatch.setattr(threads, "cores", lambda: 2)
    done = []

    def job():
        time.sleep(0.3)
        done.append(True)

    try:
        with threads.alongside(job):
            raise OSError("disk full")
    except OSError:
        assert done == [True]  # nothing of the failed block's job runs on past it
    else:
        raise AssertionError("the block's error was lost")


def test_dfid_threads_caps_the_cores(monkeypatch):
    monkeypatch.setenv("DFID_THREADS", "1")
    assert threads.cores() == 1 == threads.fft_workers()
    monkeypatch.setenv("DFID_THREADS", "not a number")
    assert threads.cores() >= 1


def test_a_replication_is_the_same_on_one_blas_thread_and_on_many(tmp_path):
    """A session resumed where BLAS has another thread count must replay bit for bit: Newton's
    drive differed by 1 % between OPENBLAS_NUM_THREADS=1 and the default before replicate
    pinned BLAS to one thread."""
    import subprocess
    import sys

    script = (
        "import hashlib, warnings; warnings.simplefilter('ignore'); import dfid\n"
        "from dfid import benches, ident, methods\n"
        "rig = benches.mild_cubic(); spec = benches.BENCHES['mild_cubic']\n"
        "drive = spec.drive(rig, 10.0, 7)\n"
        "model = ident.lstsq(drive, rig.run(drive), 400, fs=rig.fs, ridge=spec.ridge)\n"
        "r = dfid.replicate(rig, benches.lap_target(rig, 3), methods.build('newton', model), 3)\n"
        "print(hashlib.sha256(r.drive.tobytes()).hexdigest())\n"
    )
    import os

    digests = set()
    for count in ("1", "2"):
        env = {**os.environ, "OPENBLAS_NUM_THREADS": count, "OMP_NUM_THREADS": count}
        out = subprocess.run(
            [sys.executable, "-c", script], env=env, capture_output=True, text=True, check=True
        )
        digests.add(out.stdout.strip())
    assert len(digests) == 1


@pytest.fixture
def two_cores(monkeypatch):
    """The process sees two cores whatever the machine has: a test of what two cores do
    runs (and can fail) on one too."""
    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {0, 1}, raising=False)
    monkeypatch.delenv("DFID_THREADS", raising=False)
    assert threads.cores() == 2


def test_channels_map_in_order_on_the_cores_and_serially_under_a_cap(monkeypatch, two_cores):
    seen = []

    def work(c):
        seen.append(threading.current_thread().name)
        return c * c

    assert threads.map_channels(work, 7) == [c * c for c in range(7)]
    assert any(name.startswith("dfid") for name in seen)
    monkeypatch.setenv("DFID_THREADS", "1")
    seen.clear()
    assert threads.map_channels(work, 5) == [0, 1, 4, 9, 16]
    assert set(seen) == {threading.current_thread().name}  # no pool under the cap
    assert threads.map_channels(work, 0) == []


def test_alongside_splits_the_cores_and_hands_over_the_result_or_the_error(two_cores):
    seen = {}
    release = threading.Event()

    def job(x):
        seen["job"] = (threading.current_thread().name, threads.cores())
        release.wait(10)
        return x + 1

    with threads.alongside(job, 41) as done:
        seen["block"] = threads.cores()
        release.set()
    assert done.result() == 42
    assert seen["job"] == ("dfid-alongside", 1) and seen["block"] == 1
    assert threads.cores() == 2  # the share ends with the job

    def fails():
        raise ValueError("from the job")

    with threads.alongside(fails) as done:
        pass
    with pytest.raises(ValueError, match="from the job"):
        done.result()


def test_a_job_still_running_when_the_block_ends_has_all_the_cores(two_cores):
    block_done, measured = threading.Event(), threading.Event()
    seen = []

    def job():
        seen.append(threads.cores())
        block_done.wait(10)
        seen.append(threads.cores())
        measured.set()

    with threads.alongside(job) as done:
        while not seen:
            time.sleep(0.001)
    block_done.set()
    measured.wait(10)
    done.result()
    assert seen == [1, 2]


def test_alongside_on_one_core_runs_the_block_first(monkeypatch):
    monkeypatch.setenv("DFID_THREADS", "1")
    order = []
    with threads.alongside(lambda: order.append("job") or 7) as done:
        order.append("block")
    assert done.result() == 7 == done.result()
    assert order == ["block", "job"]  # and only once


def test_a_replication_is_the_same_with_its_bookkeeping_alongside_or_after(monkeypatch):
    """The callback (a session's writes and scores) runs while the method updates: same
    drives, same runs seen, read-only arrays in both orders."""
    import numpy as np

    import dfid
    from dfid import benches, ident

    rig = benches.mild_cubic()
    spec = benches.BENCHES["mild_cubic"]
    drive = spec.drive(rig, 4.0, 7)
    model = ident.lstsq(drive, rig.run(drive), 200, fs=rig.fs, ridge=spec.ridge)
    target = benches.lap_target(rig, 3)[:4000]
    results = {}
    seen = []

    def callback(run, info):
        assert not info["drive"].flags.writeable and not info["response"].flags.writeable
        seen.append((run, info["accepted"]))

    for count in ("1", "2"):
        monkeypatch.setenv("DFID_THREADS", count)

        for method in (dfid.PTFxLMS(model), dfid.NewtonILC(model)):
            r = dfid.replicate(rig, target, method, 4, callback=callback)
            results.setdefault(method.name, []).append((r.drive, r.nee_db, list(seen)))
            seen.clear()
    for a, b in results.values():
        np.testing.assert_array_equal(a[0], b[0])
        np.testing.assert_array_equal(a[1], b[1])
        assert a[2] == b[2] and len(a[2]) == 4


def test_a_method_that_writes_into_the_run_it_is_given_is_refused():
    import numpy as np
    import pytest

    import dfid
    from dfid import benches, ident

    rig = benches.linear()
    drive = np.random.default_rng(0).standard_normal((2000, 1))
    model = ident.lstsq(drive, rig.run(drive), 100, fs=rig.fs)

    class Scribbler(dfid.PTFxLMS):
        def update(self, drive, response, error):
            error *= 0.5  # would change what the session records alongside
            return super().update(drive, response, error)

    target = rig.run(np.random.default_rng(1).standard_normal((2000, 1)))
    with pytest.raises(ValueError, match="read-only"):
        dfid.replicate(rig, target, Scribbler(model), 3)
