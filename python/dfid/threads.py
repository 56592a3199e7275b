"""How many threads dfid's compiled libraries use, decided in one place.

dfid's products are many small BLAS calls (a few inputs by a few outputs per frequency line)
between FFTs. An OpenBLAS pool that spins a thread per core on each of them oversubscribes
the cores and costs up to 14× on two cores, so BLAS runs on one thread inside every dfid
product (:func:`blas_limit`). The block products split their groups of blocks over the
cores, and a batched FFT that runs alone uses them (:func:`fft_workers`). Per-channel Rust
calls (SRS, rainflow) run on the cores side by side (:func:`map_channels`); the least-squares
factorization runs on them in a fixed two-part split. ``DFID_THREADS`` caps all of them; a
worker of a parallel sweep sets it to 1. Two jobs that run side by side (a replication's
bookkeeping and its method's update, :func:`alongside`) split the cores between them.

Every parallel product here gives the same result bit for bit on any number of cores: a
session replays its runs whatever the thread count of the process that resumes it.
"""

from __future__ import annotations

import concurrent.futures
import contextlib
import ctypes
import functools
import os
import sys
import threading
from collections.abc import Callable, Iterator
from typing import TypeVar

_T = TypeVar("_T")

__all__ = [
    "alongside",
    "blas_limit",
    "cores",
    "fft_workers",
    "interruptible",
    "map_channels",
    "one_blas_thread",
    "stopping",
]

_controller = None


def _one_heap() -> None:
    """Make glibc's malloc serve every thread from the arenas it has (``M_ARENA_MAX`` = 1)
    unless ``MALLOC_ARENA_MAX`` says otherwise. dfid's worker threads allocate a few
    megabytes per group of blocks; an arena of their own keeps what they free, which at
    durability size held 90 MB more at a campaign's peak, and costs no time to share."""
    if "MALLOC_ARENA_MAX" in os.environ or not sys.platform.startswith("linux"):
        return
    try:
        libc = ctypes.CDLL(None)
        libc.mallopt(ctypes.c_int(-8), ctypes.c_int(1))  # M_ARENA_MAX
    except (OSError, AttributeError):  # not glibc
        pass


_one_heap()
_alongside = [0]  # jobs of alongside() running now
_alongside_lock = threading.Lock()


def cores() -> int:
    """Cores this process may run on, capped by ``DFID_THREADS``."""
    try:
        n = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):  # not on Linux
        n = os.cpu_count() or 1
    cap = os.environ.get("DFID_THREADS", "").strip()
    if cap.isdigit() and int(cap) > 0:
        n = min(n, int(cap))
    # While alongside() runs a job, it and the thread that started it share the cores.
    return max(1, n // (1 + _alongside[0]))


class Background:
    """The result of :func:`alongside`'s job: :meth:`result` waits for it."""

    def __init__(self, fn: Callable[..., _T], args: tuple) -> None:
        self._box: dict[str, object] = {}
        self._sharing = True

        def work() -> None:
            try:
                self._box["value"] = fn(*args)
            except BaseException as exc:  # handed to the caller by result()
                self._box["error"] = exc
            finally:
                self.unshare()

        with _alongside_lock:
            _alongside[0] += 1
        # A daemon: a caller interrupted meanwhile (Ctrl-C) abandons it rather than waits.
        self._thread = threading.Thread(target=work, name="dfid-alongside", daemon=True)
        self._thread.start()

    def unshare(self) -> None:
        """The job or the block is done: the other has the cores to itself."""
        with _alongside_lock:
            if self._sharing:
                self._sharing = False
                _alongside[0] -= 1

    def wait(self) -> None:
        """Wait for the job to end, in short joins: Ctrl-C still reaches the main thread."""
        while self._thread.is_alive():
            self._thread.join(0.05)

    def result(self):
        """The job's return value (its exception is raised here)."""
        self.wait()
        if "error" in self._box:
            raise self._box["error"]
        return self._box["value"]


class _Deferred:
    """:func:`alongside`'s job when there is one core: it runs when asked for."""

    def __init__(self, fn: Callable[..., _T], args: tuple) -> None:
        self._call: tuple | None = (fn, args)
        self._value: object = None

    def result(self):
        if self._call is not None:
            fn, args = self._call
            self._call = None
            self._value = fn(*args)
        return self._value


@contextlib.contextmanager
def alongside(fn: Callable[..., _T], *args: object) -> Iterator[Background | _Deferred]:
    """Run ``fn(*args)`` on a thread of its own while the block runs on this one, the cores
    split between them while both run (each gets half, at least one: :func:`cores`), so
    that neither oversubscribes them; whichever is still running has them all once the
    other is done.
    The block's ``as`` value has ``result()``, which waits for ``fn`` and returns its value
    (or raises its exception). If the block raises, ``fn`` is waited for before the
    exception goes on (Ctrl-C abandons it). With one core, ``fn`` runs only when
    ``result()`` is called: the block first, as in sequential code.

    ``fn`` must not touch what the block changes: they run at the same time.

    Parameters
    ----------
    fn : callable
    *args
        Its arguments.
    """
    if cores() < 2:
        yield _Deferred(fn, args)
        return
    job = Background(fn, args)
    try:
        yield job
    except Exception:
        # The block failed (a full disk): its job ends before the error goes on. A job
        # left running into what the caller does next (a resume) held threadpoolctl's
        # control of OpenBLAS, so the next campaign's one-thread limit did nothing and its
        # conjugate gradients summed on two threads: the replay parted by rounding.
        job.unshare()
        job.wait()
        raise
    finally:
        job.unshare()


def fft_workers() -> int:
    """Threads for scipy.fft's batched transforms."""
    return cores()


def map_channels(fn: Callable[[int], _T], count: int) -> list[_T]:
    """``[fn(0), ..., fn(count - 1)]``, on up to :func:`cores` threads: for compiled calls
    that release the GIL, one per channel.

    Parameters
    ----------
    fn : callable
        Takes the channel index.
    count : int
    """
    workers = min(cores(), count)
    if workers <= 1:
        return [fn(c) for c in range(count)]
    stop = threading.Event()

    def task(c: int) -> _T:
        _local.stop = stop
        try:
            return fn(c)
        finally:
            _local.stop = None

    pool = concurrent.futures.ThreadPoolExecutor(workers, thread_name_prefix="dfid")
    try:
        return list(pool.map(task, range(count)))
    except BaseException:
        # Ctrl-C (or a failed channel): the tasks that poll stopping() end at their next
        # poll, those not started are dropped, and no thread goes on computing.
        stop.set()
        raise
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


_local = threading.local()


def stopping() -> bool:
    """Whether the :func:`map_channels` call this thread works for was interrupted: a long
    task polls it between its pieces of work and returns early (its result is dropped)."""
    stop = getattr(_local, "stop", None)
    return stop is not None and stop.is_set()


@contextlib.contextmanager
def blas_limit() -> Iterator[None]:
    """Run the block with BLAS on one thread (restored afterwards)."""
    global _controller
    if _controller is None:
        import scipy.linalg  # noqa: F401  (scipy's own BLAS, loaded before the snapshot)
        from threadpoolctl import ThreadpoolController

        _controller = ThreadpoolController()
    with _controller.limit(limits=1, user_api="blas"):
        yield


def one_blas_thread(fn: Callable[..., _T]) -> Callable[..., _T]:
    """Decorate ``fn`` to run with BLAS on one thread (:func:`blas_limit`) throughout.

    Not for speed: a BLAS reduction split over threads sums in another order, so the same
    replication on 1 and on 2 threads parts by rounding, which Newton ILC's conjugate
    gradients (stopped on a tolerance) grow to 1 % of a drive. A session resumed on another
    machine, or in a process whose thread count differs, must replay its runs bit for bit.

    Parameters
    ----------
    fn : callable
    """

    @functools.wraps(fn)
    def pinned(*args: object, **kwargs: object) -> _T:
        with blas_limit():
            return fn(*args, **kwargs)

    return pinned


def interruptible(fn: Callable[..., _T], *args: object) -> _T:
    """``fn(*args)``, a compiled call that releases the GIL but cannot poll for Ctrl-C (one
    large factorization), run so that Ctrl-C still interrupts the caller at once.

    On the main thread the call runs in a daemon thread while the main thread waits in
    short joins, where Python delivers signals: Ctrl-C raises ``KeyboardInterrupt`` within
    about 50 ms, and the abandoned call finishes in the background, its result dropped.
    Elsewhere it is called directly.

    Parameters
    ----------
    fn : callable
    *args
        Its arguments.
    """
    if threading.current_thread() is not threading.main_thread():
        return fn(*args)
    box: dict[str, object] = {}

    def work() -> None:
        try:
            box["value"] = fn(*args)
        except BaseException as exc:  # handed to the caller below
            box["error"] = exc

    worker = threading.Thread(target=work, name="dfid-interruptible", daemon=True)
    worker.start()
    while worker.is_alive():
        worker.join(0.05)
    if "error" in box:
        raise box["error"]  # type: ignore[misc]
    return box["value"]  # type: ignore[return-value]
