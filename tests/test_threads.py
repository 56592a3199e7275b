"""dfid's thread decisions: BLAS on one thread inside products, restored after; the cap."""

from __future__ import annotations

import threading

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


def test_channels_map_in_order_on_the_cores_and_serially_under_a_cap(monkeypatch):
    seen = []

    def work(c):
        seen.append(threading.current_thread().name)
        return c * c

    assert threads.map_channels(work, 7) == [c * c for c in range(7)]
    if threads.cores() > 1:
        assert any(name.startswith("dfid") for name in seen)
    monkeypatch.setenv("DFID_THREADS", "1")
    seen.clear()
    assert threads.map_channels(work, 5) == [0, 1, 4, 9, 16]
    assert set(seen) == {threading.current_thread().name}  # no pool under the cap
    assert threads.map_channels(work, 0) == []
