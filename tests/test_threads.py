"""dfid's thread decisions: BLAS on one thread inside products, restored after; the cap."""

from __future__ import annotations

from threadpoolctl import threadpool_info

from dfid import threads


def blas_threads() -> set[int]:
    return {p["num_threads"] for p in threadpool_info() if p["user_api"] == "blas"}


def test_blas_runs_on_one_thread_inside_and_is_restored(monkeypatch):
    before = blas_threads()
    with threads.blas_limit():
        assert blas_threads() == {1}
    assert blas_threads() == before


def test_dfid_threads_caps_the_cores(monkeypatch):
    monkeypatch.setenv("DFID_THREADS", "1")
    assert threads.cores() == 1 == threads.fft_workers()
    monkeypatch.setenv("DFID_THREADS", "not a number")
    assert threads.cores() >= 1
