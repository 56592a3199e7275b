"""One point of a sweep, as a dask worker runs it: its campaign as a session, on one thread,
summarized for the study."""

from __future__ import annotations

import json
import math
import os
import socket
import time
import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from ...exceptions import DfidError, SessionError
from ...io import atomic_write
from ..dump import dumps
from ..inputs import BenchRig
from ..session import Session
from ..spec import Campaign, parse
from .results import COLUMNS

#: Session states a sweep takes as they are; any other resumes.
ENDED = ("finished", "aborted")


class _StopFlag:
    """True once the sweep's dask ``Event`` is set (polled at most every half second)."""

    def __init__(self, name: str | None) -> None:
        self.name = name
        self.checked = 0.0
        self.value = False

    def __bool__(self) -> bool:
        if self.name is None or self.value:
            return self.value
        now = time.monotonic()
        if now - self.checked >= 0.5:
            self.checked = now
            try:
                from distributed import Event

                self.value = Event(self.name).is_set()
            except (ImportError, ValueError, OSError):  # not inside a dask worker
                self.value = False
        return self.value


@contextmanager
def _one_thread() -> Iterator[None]:
    """A point runs on one core: dfid's FFTs (``DFID_THREADS``) and every BLAS pool."""
    from threadpoolctl import threadpool_limits

    before = os.environ.get("DFID_THREADS")
    os.environ["DFID_THREADS"] = "1"
    try:
        with threadpool_limits(1):
            yield
    finally:
        if before is None:
            os.environ.pop("DFID_THREADS", None)
        else:
            os.environ["DFID_THREADS"] = before


def _worst(values, how: str) -> float | None:
    a = np.asarray([float(v) for v in values], dtype=float)
    if a.size == 0 or np.all(np.isnan(a)):
        return None
    if how == "max":
        return float(np.nanmax(a))
    if how == "min":
        return float(np.nanmin(a))
    if how == "abs":
        return float(a[np.nanargmax(np.abs(a))])
    return float(a[np.nanargmax(np.abs(a - 1))])  # farthest from 1


def summarize(session, config: Campaign, tol_db: float | None = None) -> dict:
    """What a point's session holds, as one results row plus its NEE history.

    Parameters
    ----------
    session : Session
    config : Campaign
        The point's campaign (for the noise-free bench of a noisy one).
    tol_db : float, optional
        The study's tolerance: ``runs_to_tol`` is the first run whose worst channel is
        at or below it (run 0 plays the initial drive).

    Returns
    -------
    dict
        :data:`COLUMNS` (without ``point``, ``wall_s``, ``attempts`` and ``worker``) plus
        ``nee_db`` (runs × channels) and ``accepted``.
    """
    from ...metrics import nee_db as nee_of

    runs = session.runs
    manifest = session.manifest
    out: dict = dict.fromkeys(COLUMNS[1:-4])
    out.update(status=manifest["status"], message=manifest.get("message", ""))
    out["runs"] = len(runs)
    out["rejected"] = sum(not r["accepted"] for r in runs)
    history = [[float(v) for v in r["metrics"]["nee_db"]] for r in runs]
    out["nee_db"] = history
    out["accepted"] = [bool(r["accepted"]) for r in runs]
    worst = [max(h) for h in history]
    reached = [i for i, w in enumerate(worst) if tol_db is not None and w <= tol_db]
    out["runs_to_tol"] = reached[0] if reached else None
    accepted = [w for w, ok in zip(worst, out["accepted"], strict=True) if ok]
    out["final_nee_db"] = accepted[-1] if accepted else None
    if not runs:
        return out
    best = session.best_run()
    rec = runs[best]
    out["best_run"] = best
    out["best_nee_db"] = worst[best]
    metrics, acceptance = rec["metrics"], rec.get("acceptance", {})
    out["spectral_nee_db"] = _worst(metrics["spectral_nee_db"], "max")
    out["rms_ratio_db"] = _worst(metrics["rms_ratio_db"], "abs")
    out["trac"] = _worst(metrics["trac"], "min")
    out["pseudo_damage_ratio"] = _worst(metrics["pseudo_damage_ratio"], "one")
    for key in ("global_rms_db", "global_asd_db", "global_srs_db"):
        out[key] = float(acceptance[key]) if key in acceptance else None
    rig = config.rig
    if isinstance(rig, BenchRig) and rig.snr_db is not None and math.isfinite(rig.snr_db):
        from ...benches import BENCHES

        clean = BENCHES[rig.bench].make(**rig.options)
        target = session.target().data
        y = clean.run(session.drive(best).data)
        out["clean_nee_db"] = float(np.max(nee_of(target - y, target)))
    return out


def run_point(task: dict) -> dict:
    """Run (or go on with) one point's campaign in its session folder; what dask runs.

    Parameters
    ----------
    task : dict
        ``id``, ``campaign``, ``base``, ``source``, ``folder``, ``summary`` (the
        ``points/<id>.json`` path), ``tol_db`` and ``event`` (the sweep's stop event's name,
        or None).

    Returns
    -------
    dict
        :func:`summarize`'s row with ``point``, ``wall_s`` (summed over the attempts that
        got to write it), ``attempts`` and ``worker``; ``status`` is ``"not started"`` for a
        point the sweep was stopped before.
    """
    from .. import lifecycle

    started = time.perf_counter()
    folder, summary_path = Path(task["folder"]), Path(task["summary"])
    previous: dict = {}
    if summary_path.exists():
        try:
            previous = json.loads(summary_path.read_text())
        except (OSError, json.JSONDecodeError):
            previous = {}
    config = parse(task["campaign"], task["source"], task["base"])
    session = None
    if (folder / "manifest.json").exists():
        try:
            session = Session.open(folder)  # every listed file against its checksum
        except SessionError as exc:
            return _damaged(task, previous, exc, started)
        if session.manifest["status"] in ENDED and previous.get("runs") == len(session.runs):
            return previous  # finished before: nothing to do
    stop = _StopFlag(task.get("event"))
    if stop:
        return {**previous, "point": task["id"], "status": previous.get("status", "not started")}
    error = None
    with _one_thread(), warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("default")  # once per place and point (filters reset them)
        try:
            built = None
            if session is None or not session.runs:
                session, built = lifecycle.start(config, folder, dumps(task["campaign"]))
            lifecycle.go(session, config, built=built, progress=False, stop_requested=stop)  # type: ignore[arg-type]
        except (DfidError, OSError) as exc:  # the point failed; the sweep goes on
            error = f"{type(exc).__name__}: {exc}"
        if session is not None and (folder / "manifest.json").exists():
            row = summarize(session, config, task.get("tol_db"))
        else:  # failed before its session existed (e.g. identification)
            row = {"status": "failed", "runs": 0, "nee_db": [], "accepted": []}
    row["warnings"] = sorted({f"{w.category.__name__}: {w.message}" for w in caught})
    if error is not None:
        row["message"] = error
        if row["status"] == "running":
            row["status"] = "failed"
    row["point"] = task["id"]
    row["wall_s"] = float(previous.get("wall_s") or 0.0) + time.perf_counter() - started
    row["attempts"] = int(previous.get("attempts") or 0) + 1
    row["worker"] = f"{socket.gethostname()}:{os.getpid()}"
    summary_path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write(summary_path, json.dumps(row, indent=1, allow_nan=True).encode())
    return row


def _damaged(task: dict, previous: dict, exc: Exception, started: float) -> dict:
    """The row of a point whose session folder is damaged: neither finished nor resumable
    (its runs cannot be replayed), so it is recorded as such, with what to do."""
    row = {
        **{k: previous[k] for k in ("runs", "nee_db", "accepted") if k in previous},
        "status": "damaged",
        "message": f"{exc}; remove {task['folder']} to run the point again",
        "point": task["id"],
        "wall_s": float(previous.get("wall_s") or 0.0) + time.perf_counter() - started,
        "attempts": int(previous.get("attempts") or 0) + 1,
        "worker": f"{socket.gethostname()}:{os.getpid()}",
    }
    summary_path = Path(task["summary"])
    summary_path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write(summary_path, json.dumps(row, indent=1, allow_nan=True).encode())
    return row
