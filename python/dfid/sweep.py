"""Parameter studies: a grid of campaigns, each point a session, run on dask.distributed.

A sweep file holds a campaign (``[campaign]``, its tables nested exactly as ``dfid replicate``
takes them), a ``[grid]`` of dotted campaign keys to lists of values, whose product is the
sweep, and optionally ``[[cases]]``, a list of overrides that extend the product (or, with
``combine = "product"``, multiply it) and ``[sweep]`` options:

.. code-block:: toml

    [sweep]
    name = "methods"            # a label for the report
    tol_db = -50.0              # the study's tolerance: results count runs to reach it
    combine = "append"          # [[cases]] after the product; "product": every case × it

    [campaign.rig]
    bench = "linear"
    [campaign.target]
    lap = true
    [campaign.method]
    name = "newton"
    [campaign.run]
    iterations = 10

    [grid]
    "rig.bench" = ["linear", "mild_cubic"]
    "target.seed" = [0, 1, 2]

    [[cases]]                   # a case that changes the method (or the rig's or target's
    "method.name" = "pt"        # kind) starts that table afresh
    "run.iterations" = 30

Every point is checked against :mod:`dfid.schema` before anything runs. A point is named by
a hash of its whole campaign (``DIR/<id>/`` is its session), so running the same sweep again
finds its points: finished ones are taken as they are, unfinished ones resume from their
sessions. What a point produced is also kept as ``DIR/points/<id>.json`` (status, metrics,
NEE per run), from which ``DIR/results.csv`` (and ``results.parquet`` with pyarrow) and the
study report are made.

Points run as dask tasks (:func:`run_point`, one thread each, BLAS on one thread): on an
embedded ``LocalCluster`` by default, or on any dask cluster whose workers have dfid
installed and see ``DIR`` at the same path. A worker that dies mid-campaign has its point
rescheduled by dask; the point resumes from its session, whose lock and replay make sure
no run is lost or recorded twice.
"""

from __future__ import annotations

import csv
import hashlib
import io as _io
import itertools
import json
import math
import os
import socket
import time
import uuid
import warnings
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .config import dumps
from .exceptions import DfidError, MissingDependencyError, SessionError
from .io import atomic_write
from .schema import SCHEMA, ConfigError, default
from .session import Session, stop_on_interrupt

__all__ = [
    "COLUMNS",
    "ENDED",
    "Point",
    "Sweep",
    "SweepError",
    "load",
    "opened",
    "results",
    "run",
    "run_point",
    "summarize",
    "write_results",
]

#: The result columns after the grid's keys, in ``results.csv``'s order.
COLUMNS = (
    "point",
    "status",
    "message",
    "runs",
    "rejected",
    "runs_to_tol",
    "final_nee_db",
    "best_run",
    "best_nee_db",
    "clean_nee_db",
    "spectral_nee_db",
    "rms_ratio_db",
    "trac",
    "pseudo_damage_ratio",
    "global_rms_db",
    "global_asd_db",
    "global_srs_db",
    "warnings",
    "wall_s",
    "attempts",
    "worker",
)

#: Session states a sweep takes as they are; any other resumes.
ENDED = ("finished", "aborted")

_SWEEP_KEYS = {"name", "tol_db", "combine"}

#: Tables whose keys a dotted key descends into (``target.prepare.band``,
#: ``rig.options.order``); anything deeper is set inside the key's table value.
_TABLES = {*SCHEMA, "target.prepare", "rig.options"}


class SweepError(DfidError, RuntimeError):
    """A sweep cannot run as asked (its cluster, its folder, its workers)."""


@dataclass(frozen=True)
class Point:
    """One campaign of a sweep.

    Attributes
    ----------
    id : str
        12 hex digits of the SHA-256 of the campaign: its folder's name.
    overrides : dict
        The dotted keys the grid and the case set, to their values.
    campaign : dict
        The whole campaign, as ``dfid replicate`` would read it.
    """

    id: str
    overrides: dict
    campaign: dict = field(repr=False)


@dataclass(frozen=True)
class Sweep:
    """A sweep file, read and checked (:func:`load`).

    Attributes
    ----------
    source : str
        The file, for messages.
    base : Path
        Where the campaigns' relative paths start (the file's folder).
    text : str
        The file as written.
    name : str
    tol_db : float or None
        The study's tolerance (default the campaign's ``[run] tol_db``).
    keys : list of str
        The dotted keys the points differ in, in the file's order.
    points : list of Point
    """

    source: str
    base: Path
    text: str
    name: str
    tol_db: float | None
    keys: list[str]
    points: list[Point]


def _flatten(table: dict, prefix: str = "") -> dict:
    """Dotted keys of ``table``: TOML's ``[grid] rig.bench = [...]`` is a nested table."""
    out = {}
    for key, value in table.items():
        dotted = f"{prefix}{key}"
        if isinstance(value, dict) and (dotted in _TABLES if prefix else key in _TABLES):
            out.update(_flatten(value, dotted + "."))
        else:
            out[dotted] = value
    return out


#: What each table is: a point that changes it (another rig or target kind, another method)
#: starts the table afresh, since the campaign's other keys there belong to its own kind.
_KINDS = {
    "rig": ("bench", "acoustic", "factory"),
    "target": ("service", "lap", "acoustic", "file"),
    "method": ("name",),
}


def _apply(campaign: dict, overrides: dict) -> dict:
    """A copy of ``campaign`` with each dotted key set; a table whose kind the overrides
    change (:data:`_KINDS`) keeps only what they set."""
    out = json.loads(json.dumps(campaign))
    for table, kinds in _KINDS.items():
        given = [k for k in kinds if f"{table}.{k}" in overrides]
        if not given:
            continue
        base = out.get(table, {})
        if table == "method":
            changed = overrides["method.name"] != base.get("name", default("method", "name"))
        else:
            changed = not any(k in base for k in given)
        if changed:
            out[table] = {}
    for dotted, value in overrides.items():
        parts = dotted.split(".")
        node = out
        for part in parts[:-1]:
            node = node.setdefault(part, {})
            if not isinstance(node, dict):
                raise ValueError(dotted)
        node[parts[-1]] = json.loads(json.dumps(value))
    return out


def _lookup(campaign: dict, dotted: str) -> object:
    """The campaign's value at a dotted key (None where it leaves it to the default)."""
    node: object = campaign
    for part in dotted.split("."):
        if not isinstance(node, dict) or part not in node:
            return None
        node = node[part]
    return node


def _digest(campaign: dict) -> str:
    text = json.dumps(campaign, sort_keys=True, separators=(",", ":"), allow_nan=True)
    return hashlib.sha256(text.encode()).hexdigest()[:12]


def _describe(overrides: dict) -> str:
    return ", ".join(f"{k}={_cell(v)}" for k, v in overrides.items()) or "the campaign alone"


def load(path: str | os.PathLike) -> Sweep:
    """Read a sweep file and check every point's campaign.

    Parameters
    ----------
    path : path

    Returns
    -------
    Sweep

    Raises
    ------
    ConfigError
        The file is not valid TOML, a table or key is unknown, a grid value is not a
        non-empty list, two points are the same campaign, or a point's campaign breaks
        :mod:`dfid.schema` (the message names the point).
    """
    import tomllib

    from .config import Config

    path = Path(path)
    source = str(path)
    try:
        text = path.read_text()
        raw = tomllib.loads(text)
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(source, "", "", f"cannot be read: {exc}") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(source, "", "", f"not valid TOML ({exc})") from None
    for table in raw:
        if table not in ("sweep", "campaign", "grid", "cases"):
            raise ConfigError(
                source,
                table,
                "",
                "unknown table; a sweep has [sweep], [campaign], [grid], [[cases]]",
            )
    options = raw.get("sweep", {})
    for key in options:
        if key not in _SWEEP_KEYS:
            raise ConfigError(
                source, "sweep", key, f"unknown key; known: {', '.join(sorted(_SWEEP_KEYS))}"
            )
    combine = options.get("combine", "append")
    if combine not in ("append", "product"):
        raise ConfigError(
            source, "sweep", "combine", f'must be "append" or "product", got {combine!r}'
        )
    tol = options.get("tol_db", raw.get("campaign", {}).get("run", {}).get("tol_db"))
    if tol is not None and (
        not isinstance(tol, (int, float)) or isinstance(tol, bool) or not math.isfinite(tol)
    ):
        raise ConfigError(source, "sweep", "tol_db", f"must be a number (dB), got {tol!r}")
    campaign = raw.get("campaign")
    if not isinstance(campaign, dict) or not campaign:
        raise ConfigError(
            source, "campaign", "", "is missing: a sweep needs the campaign it varies"
        )

    grid = _flatten(raw.get("grid", {}))
    for key, values in grid.items():
        if not isinstance(values, list) or not values:
            raise ConfigError(
                source, "grid", key, f"must be a non-empty list of values, got {values!r}"
            )
    cases = raw.get("cases", [])
    if not isinstance(cases, list) or not all(isinstance(c, dict) for c in cases):
        raise ConfigError(source, "cases", "", "must be an array of tables: [[cases]]")
    cases = [_flatten(c) for c in cases]
    for key in [*grid, *(k for c in cases for k in c)]:
        if key.split(".")[0] not in SCHEMA:
            raise ConfigError(
                source,
                "grid" if key in grid else "cases",
                key,
                f"names no campaign table ({', '.join(SCHEMA)})",
            )

    product = [dict(zip(grid, values, strict=True)) for values in itertools.product(*grid.values())]
    if not grid:
        product = [] if cases else [{}]
    if combine == "product" and cases:
        combos = [{**case, **p} for case in cases for p in product or [{}]]
    else:
        combos = product + cases

    keys: list[str] = []
    for combo in combos:
        keys += [k for k in combo if k not in keys]
    points: list[Point] = []
    seen: dict[str, int] = {}
    for n, overrides in enumerate(combos):
        where = f"{source}, point {n} ({_describe(overrides)})"
        try:
            point_campaign = _apply(campaign, overrides)
        except ValueError as exc:
            raise ConfigError(
                source, "grid", str(exc), "sets a key inside a value that is not a table"
            ) from None
        Config(point_campaign, path.resolve().parent, where)
        pid = _digest(point_campaign)
        if pid in seen:
            raise ConfigError(
                source,
                "grid",
                "",
                f"points {seen[pid]} and {n} are the same campaign ({_describe(overrides)})",
            )
        seen[pid] = n
        points.append(Point(pid, overrides, point_campaign))
    return Sweep(
        source,
        path.resolve().parent,
        text,
        str(options.get("name", path.stem)),
        None if tol is None else float(tol),
        keys,
        points,
    )


# --- one point, on a worker -------------------------------------------------------------------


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


def summarize(session, config, tol_db: float | None = None) -> dict:
    """What a point's session holds, as one results row plus its NEE history.

    Parameters
    ----------
    session : Session
    config : Config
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
    from .metrics import nee_db as nee_of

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
    rig = config.raw["rig"]
    if "bench" in rig and math.isfinite(rig.get("snr_db", math.inf)):
        from .benches import BENCHES

        clean = BENCHES[rig["bench"]].make(**rig.get("options", {}))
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
    from . import campaign as campaigns
    from .config import Config

    started = time.perf_counter()
    folder, summary_path = Path(task["folder"]), Path(task["summary"])
    previous: dict = {}
    if summary_path.exists():
        try:
            previous = json.loads(summary_path.read_text())
        except (OSError, json.JSONDecodeError):
            previous = {}
    config = Config(task["campaign"], Path(task["base"]), task["source"])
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
            rig = None
            if session is None or not session.runs:
                session, rig = campaigns.start(config, folder, dumps(task["campaign"]))
            campaigns.go(session, config, rig=rig, progress=False, stop_requested=stop)  # type: ignore[arg-type]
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


# --- the whole sweep, from the client ------------------------------------------------------


def _cell(v: object) -> str:
    if v is None:
        return ""
    if isinstance(v, (list, dict)):
        return json.dumps(v)
    if isinstance(v, float):
        return repr(v)
    return str(v)


def _summary(out: Path, point_id: str) -> dict:
    f = out / "points" / f"{point_id}.json"
    try:
        return json.loads(f.read_text())
    except FileNotFoundError:
        return {"status": "pending"}
    except (OSError, json.JSONDecodeError):
        return {"status": "pending", "message": f"{f} cannot be read"}


def results(
    sweep: Sweep, out: str | os.PathLike, known: dict[str, dict] | None = None
) -> list[dict]:
    """One row per point: its grid values and what its ``points/<id>.json`` holds
    (``status`` ``"pending"`` where there is none yet).

    Parameters
    ----------
    sweep : Sweep
    out : path
        The sweep's folder.
    known : dict, optional
        Summaries already read, by point id (filled in with those read now).
    """
    out = Path(out)
    known = {} if known is None else known
    rows = []
    for point in sweep.points:
        row: dict = {k: _lookup(point.campaign, k) for k in sweep.keys}
        if point.id not in known:
            known[point.id] = _summary(out, point.id)
        summary = known[point.id]
        row.update({c: summary.get(c) for c in COLUMNS})
        row["point"] = point.id
        row["method"] = point.campaign.get("method", {}).get("name", default("method", "name"))
        row["warning_texts"] = summary.get("warnings") or []
        row["warnings"] = len(row["warning_texts"])
        row["nee_db"] = summary.get("nee_db", [])
        row["accepted"] = summary.get("accepted", [])
        rows.append(row)
    return rows


def write_results(
    sweep: Sweep, out: str | os.PathLike, known: dict[str, dict] | None = None
) -> list[Path]:
    """Write ``results.csv`` (and ``results.parquet`` when pyarrow is installed).

    Parameters
    ----------
    sweep : Sweep
    out : path
    known : dict, optional
        As :func:`results` takes it.

    Returns
    -------
    list of Path
    """
    out = Path(out)
    rows = results(sweep, out, known)
    columns = [*sweep.keys, *COLUMNS]
    buffer = _io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(columns)
    for row in rows:
        writer.writerow([_cell(row[c]) for c in columns])
    atomic_write(out / "results.csv", buffer.getvalue().encode())
    written = [out / "results.csv"]
    try:
        import pyarrow as pa  # type: ignore[import-untyped]
        import pyarrow.parquet as pq  # type: ignore[import-untyped]
    except ImportError:
        return written
    table = pa.table(
        {c: [_cell(row[c]) if c in sweep.keys else row[c] for row in rows] for c in columns}
    )
    atomic_write(out / "results.parquet", lambda fh: pq.write_table(table, fh))
    written.append(out / "results.parquet")
    return written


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
    from . import __version__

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
    from . import __version__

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

    from . import threads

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
        client = distributed.Client(scheduler, timeout="10s")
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
    from .session import _try_lock, open_lock

    fd = open_lock(out / ".sweep.lock")
    try:
        if not _try_lock(fd):
            raise SweepError(f"another dfid sweep is running in {out}")
        yield
    finally:
        os.close(fd)


def _run(sweep: Sweep, out: Path, scheduler, workers, progress, verbose, say) -> list[dict]:
    from .progress import ProgressBar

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
    distributed = _dask()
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
        try:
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
                    for future in done:
                        row = _collect(future, task_of[future])
                        known[row["point"]] = row
                        counts[row["status"]] = counts.get(row["status"], 0) + 1
                        if verbose and not bar.enabled:
                            say(_line(row, task_of[future]))
                    if done:
                        write_results(sweep, out, known)
                        ended = sum(counts.values())
                        bar.update(ended, ", ".join(f"{v} {k}" for k, v in sorted(counts.items())))
        finally:
            if pending:
                client.cancel(list(pending))
            bar.close()
            write_results(sweep, out, known)
    return results(sweep, out, known)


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
