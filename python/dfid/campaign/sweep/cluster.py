"""The whole sweep, from the client: the dask cluster (a local one over TLS by default), the
workers checked, the points handed out and collected, and the folder claimed for one sweep
at a time."""

from __future__ import annotations

import json
import os
import uuid
import warnings
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

from ...exceptions import MissingDependencyError, SessionError
from ...io import atomic_write
from ..replay import stop_on_interrupt
from ..session import Session
from .grid import Point, Sweep, SweepError, _describe, load
from .point import ENDED, run_point
from .results import results, write_results


def _task(sweep: Sweep, point: Point, out: Path, event: str | None) -> dict:
    return {
        "id": point.id,
        "campaign": point.campaign,
        "base": str(sweep.base),
        "source": f"{sweep.source}, point {point.id} ({_describe(point.overrides)})",
        "folder": str(out / point.id),
        "summary": str(out / "points" / f"{point.id}.json"),
        "tol_db": sweep.tol_db,
        "event": event,
    }


def _dask():
    try:
        import cryptography  # noqa: F401  (the local cluster's TLS)
        import distributed
    except ImportError:
        raise MissingDependencyError(
            "dfid sweep runs on dask.distributed over TLS: pip install 'dfid[sweep]'"
        ) from None
    return distributed


def _version() -> str:
    from ... import __version__

    return __version__


def _sees(path: str) -> bool:
    return os.path.exists(path)


def _ask(client, fn, *args) -> tuple[dict, list[str]]:
    """``fn(*args)`` on every worker: the answers of those that gave one, and the workers
    that left while asked (their connection closed or timed out). Any other error is a
    worker that cannot run dfid."""
    answers = client.run(fn, *args, on_error="return")
    gone = [w for w, v in answers.items() if isinstance(v, (OSError, TimeoutError))]
    broken = {w: v for w, v in answers.items() if isinstance(v, BaseException) and w not in gone}
    if broken:
        w, exc = next(iter(broken.items()))
        raise SweepError(
            f"the cluster's worker {w} cannot run dfid ({type(exc).__name__}: {exc}): "
            "pip install dfid on every worker"
        )
    return {w: v for w, v in answers.items() if w not in gone}, gone


def _check_workers(client, out: Path) -> int:
    """The cluster's workers run this dfid and see the sweep's folder; how many there are.
    A worker that leaves while it is checked (dies at start-up) is left out, with a word."""
    from ... import __version__

    try:
        versions, gone = _ask(client, _version)
    except SweepError:
        raise
    except Exception as exc:  # e.g. a call dask could not send at all
        raise SweepError(
            f"the cluster's workers cannot run dfid ({type(exc).__name__}: {exc}): "
            "pip install dfid on every worker"
        ) from None
    if not versions:
        raise SweepError(
            "the dask cluster has no workers"
            + (f" (the {len(gone)} it had left while they were checked)" if gone else "")
        )
    other = {w: v for w, v in versions.items() if v != __version__}
    if other:
        raise SweepError(
            f"workers run another dfid than {__version__}: "
            + ", ".join(f"{w} ({v})" for w, v in list(other.items())[:3])
        )
    probe = out / f".probe-{uuid.uuid4().hex}"
    probe.write_bytes(b"")
    try:
        seen, left = _ask(client, _sees, str(probe))
    finally:
        probe.unlink(missing_ok=True)
    blind = [w for w, ok in seen.items() if not ok and w in versions]
    trimmed, last = _ask(client, _trim_threshold)
    gone = sorted(set(gone) | set(left) | set(last))
    trimmed = {w: v for w, v in trimmed.items() if v is not None}
    if trimmed:
        warnings.warn(
            f"workers {', '.join(list(trimmed)[:3])} run with MALLOC_TRIM_THRESHOLD_="
            f"{next(iter(trimmed.values()))} (dask's nanny default), which makes a campaign "
            "about 2x slower: start them with "
            "DASK_DISTRIBUTED__NANNY__PRE_SPAWN_ENVIRON__MALLOC_TRIM_THRESHOLD_=None",
            stacklevel=3,
        )
    if blind:
        raise SweepError(
            f"workers {', '.join(blind[:3])} do not see {out}: the sweep's folder must be on a "
            "filesystem every worker mounts at the same path"
        )
    alive = [w for w in versions if w not in gone]
    if not alive:
        raise SweepError("every worker of the dask cluster left while it was checked")
    if gone:
        warnings.warn(
            f"workers {', '.join(gone[:3])} left the cluster while they were checked; the "
            f"sweep goes on with the other {len(alive)} (and any that join)",
            stacklevel=3,
        )
    return len(alive)


_TRIM = "distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_"
#: How long ``--scheduler`` is tried before the sweep gives up on it (dask retries a refused
#: connection until then).
CONNECT_TIMEOUT = "10s"


def _trim_threshold() -> str | None:
    return os.environ.get("MALLOC_TRIM_THRESHOLD_")


def _dashboard(client) -> str:
    try:
        import bokeh  # noqa: F401
    except ImportError:
        return "no dashboard (pip install bokeh to watch the workers)"
    return f"dashboard {client.dashboard_link}"


@contextmanager
def _client(scheduler: str | None, workers: int | None, say: Callable[[str], None]):
    distributed = _dask()
    import logging

    from ... import threads

    if scheduler is None:
        n = threads.cores() if workers is None else int(workers)
        if n < 1:
            raise SweepError(f"--workers must be at least 1, got {n}")
        pinned = {
            k: "1"
            for k in ("DFID_THREADS", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")
        }
        import dask

        # A nanny sets its workers' variables in this process's environment before it
        # spawns them (OMP_NUM_THREADS=1 and others) and leaves them: they are put back.
        saved = dict(os.environ)
        with (
            # dask's nannies start workers with MALLOC_TRIM_THRESHOLD_=65536, which hands
            # every large array back to the kernel when freed: a campaign then runs 2x slower.
            dask.config.set({_TRIM: None}),
            distributed.LocalCluster(
                n_workers=n,
                threads_per_worker=1,
                processes=True,
                dashboard_address="127.0.0.1:0",
                host="127.0.0.1",
                silence_logs=logging.ERROR,
                env=pinned,
                # TLS with certificates made for this cluster alone, the workers' and this
                # client's: no other process, another local user's included, can connect
                # and hand the workers code.
                security=True,
            ) as cluster,
            distributed.Client(cluster) as client,
        ):
            say(f"a local dask cluster of {n} workers; {_dashboard(client)}")
            try:
                yield client
            finally:
                os.environ.clear()
                os.environ.update(saved)
        return
    try:
        client = distributed.Client(scheduler, timeout=CONNECT_TIMEOUT)
    except (OSError, TimeoutError, ValueError) as exc:
        raise SweepError(f"cannot reach the dask scheduler at {scheduler}: {exc}") from None
    with client:
        say(f"dask scheduler {scheduler}; its {_dashboard(client)} (if it serves one)")
        yield client


def run(
    sweep: Sweep,
    out: str | os.PathLike,
    *,
    scheduler: str | None = None,
    workers: int | None = None,
    progress: bool | None = None,
    verbose: bool = False,
    say: Callable[[str], None] | None = None,
) -> list[dict]:
    """Run every point of ``sweep`` not yet finished in ``out``, on dask.distributed.

    The first Ctrl-C asks every point to stop after its current run (their sessions are
    *stopped*, resumable: run the same sweep again); a second one stops at once (the points
    running then resume from their last recorded run).

    Parameters
    ----------
    sweep : Sweep
    out : path
        The sweep's folder: a session per point, ``points/``, ``results.csv``.
    scheduler : str, optional
        A dask scheduler's address (``tcp://host:8786``); default an embedded
        ``LocalCluster``.
    workers : int, optional
        The local cluster's worker processes (default one per core; one thread each).
    progress : bool, optional
        A progress bar over the points (default: on a terminal).
    verbose : bool
        Without a bar, ``say`` a line per point as it ends.
    say : callable, optional
        ``say(text)`` for what is happening (the dashboard's address).

    Returns
    -------
    list of dict
        :func:`results`' rows.

    Raises
    ------
    SweepError
        The scheduler cannot be reached, its workers lack this dfid or do not see ``out``,
        or another ``dfid sweep`` is running in ``out``.
    SessionError
        ``out`` holds a session, or a damaged sweep record.
    KeyboardInterrupt
        On the second Ctrl-C.
    """
    out = Path(out).resolve()
    say = say or (lambda text: None)
    if not out.exists():
        _dask()  # a new sweep has every point to run: without dask, make nothing
    out.mkdir(parents=True, exist_ok=True)
    if (out / "manifest.json").exists():
        raise SessionError(f"{out} is a campaign session, not a sweep's folder")
    with _holding(out):
        return _run(sweep, out, scheduler, workers, progress, verbose, say)


@contextmanager
def _holding(out: Path) -> Iterator[None]:
    """One ``dfid sweep`` at a time in a folder (an ``flock``, dropped if the process dies)."""
    from ..session.files import open_lock, try_lock

    fd = open_lock(out / ".sweep.lock")
    try:
        if not try_lock(fd):
            raise SweepError(f"another dfid sweep is running in {out}")
        yield
    finally:
        os.close(fd)


def _run(sweep: Sweep, out: Path, scheduler, workers, progress, verbose, say) -> list[dict]:
    from ...progress import ProgressBar

    todo = [p for p in sweep.points if not _done(out, p)]
    if todo:
        _dask()  # without it, refused before anything is written
    _claim(sweep, out)
    if len(todo) < len(sweep.points):
        say(f"{len(sweep.points) - len(todo)} of {len(sweep.points)} points finished before")
    known: dict[str, dict] = {}
    write_results(sweep, out, known)
    if not todo:
        return results(sweep, out, known)
    bar = ProgressBar(len(sweep.points), "point", enabled=progress)
    counts: dict[str, int] = {}
    for point in sweep.points:
        if point not in todo:
            status = str(known[point.id].get("status"))
            counts[status] = counts.get(status, 0) + 1
    with _client(scheduler, workers, say) as client:
        if scheduler is not None:
            n = _check_workers(client, out)
            say(f"{n} workers")
        event = f"dfid-sweep-{uuid.uuid4().hex}"
        tasks = [_task(sweep, p, out, event) for p in todo]
        futures = client.map(
            run_point, tasks, key=[f"dfid-point-{p.id}-{event[-8:]}" for p in todo], pure=False
        )
        task_of = dict(zip(futures, tasks, strict=True))
        pending = set(futures)

        def ended(done: set) -> None:
            for future in done:
                row = _collect(future, task_of[future])
                known[row["point"]] = row
                counts[row["status"]] = counts.get(row["status"], 0) + 1
                if verbose and not bar.enabled:
                    say(_line(row, task_of[future]))
            write_results(sweep, out, known)
            bar.update(
                sum(counts.values()), ", ".join(f"{v} {k}" for k, v in sorted(counts.items()))
            )

        try:
            _wait(client, pending, event, ended, say)
        finally:
            if pending:
                client.cancel(list(pending))
            bar.close()
            write_results(sweep, out, known)
    return results(sweep, out, known)


def _wait(client, pending: set, event: str, ended, say) -> None:
    """Until no future in ``pending`` is left, hand each batch that finishes to ``ended``;
    on the first Ctrl-C, set ``event`` so every point stops after its current run."""
    distributed = _dask()
    with stop_on_interrupt() as stops:
        asked = False
        while pending:
            try:
                distributed.wait(pending, timeout=0.5, return_when="FIRST_COMPLETED")
            except TimeoutError:
                pass
            done = {f for f in pending if f.done()}
            pending -= done
            if stops and not asked:
                asked = True
                distributed.Event(event, client=client).set()
                say("stopping: every point ends after its current run (Ctrl-C again: now)")
            if done:
                ended(done)


def _line(row: dict, task: dict) -> str:
    nee = row.get("final_nee_db")
    told = f", final NEE {nee:.1f} dB" if isinstance(nee, float) else ""
    what = task["source"].split(", point ", 1)[-1]
    return f"point {what}: {row['status']} after {row.get('runs', 0)} runs{told}"


def _collect(future, task: dict) -> dict:
    """A finished task's summary; a task dask gave up on is recorded as failed."""
    if future.status == "finished":
        return {"point": task["id"], **future.result()}
    exc = future.exception()
    path = Path(task["summary"])
    row = {}
    if path.exists():
        try:
            row = json.loads(path.read_text())
        except (OSError, json.JSONDecodeError):
            row = {}
    row.update(
        point=task["id"],
        status="failed",
        message=f"{type(exc).__name__}: {exc}",
        attempts=int(row.get("attempts") or 0) + 1,
    )
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write(path, json.dumps(row, indent=1, allow_nan=True).encode())
    return row


def _done(out: Path, point: Point) -> bool:
    """Whether ``point`` finished before: its row and its session agree, and every file its
    session lists matches its checksum (a damaged run file is not a finished point)."""

    f = out / "points" / f"{point.id}.json"
    if not f.exists() or not (out / point.id / "manifest.json").exists():
        return False
    try:
        row = json.loads(f.read_text())
        session = Session.open(out / point.id)
    except (OSError, json.JSONDecodeError, SessionError):
        return False
    return session.manifest["status"] in ENDED and row.get("runs") == len(session.runs)


def _claim(sweep: Sweep, out: Path) -> None:
    """Record the sweep in ``out/sweep.json`` and its file's text in ``out/sweep.toml``,
    for the report (a sweep run again in the folder, perhaps grown, replaces them)."""
    record = out / "sweep.json"
    if record.exists():
        try:
            known = json.loads(record.read_text())
        except (OSError, json.JSONDecodeError, UnicodeDecodeError) as exc:
            raise SessionError(
                f"{record} is damaged ({exc}). It holds only what dfid sweep writes again "
                "from the sweep's TOML (the points' sessions are kept beside it): delete it, "
                "then run the same command again to go on"
            ) from None
        if not isinstance(known, dict) or known.get("format") != "dfid-sweep":
            raise SessionError(f"{out} holds a sweep.json that is not a dfid sweep's")
    atomic_write(out / "sweep.toml", sweep.text.encode())
    payload = {
        "format": "dfid-sweep",
        "name": sweep.name,
        "source": sweep.source,
        "base": str(sweep.base),
        "tol_db": sweep.tol_db,
        "keys": sweep.keys,
        "points": [{"id": p.id, "overrides": p.overrides} for p in sweep.points],
    }
    atomic_write(record, json.dumps(payload, indent=1, allow_nan=True).encode())


def opened(out: str | os.PathLike) -> Sweep:
    """The sweep recorded in a sweep folder (``sweep.toml``), for ``dfid report DIR``.

    Parameters
    ----------
    out : path

    Raises
    ------
    SessionError
        ``out`` holds no sweep.
    """
    out = Path(out)
    if not (out / "sweep.json").exists() or not (out / "sweep.toml").exists():
        raise SessionError(f"{out} holds no sweep (no sweep.json)")
    try:
        recorded = json.loads((out / "sweep.json").read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise SessionError(f"{out}/sweep.json is damaged: {exc}") from None
    sweep = load(out / "sweep.toml")
    base = Path(recorded.get("base", out))
    return Sweep(
        recorded.get("source", sweep.source),
        base,
        sweep.text,
        sweep.name,
        sweep.tol_db,
        sweep.keys,
        sweep.points,
    )
