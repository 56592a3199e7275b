"""Replication sessions on disk that lose nothing.

A session folder holds::

    manifest.json        what is in the folder: configuration, channels, status, every
                         completed run with its metrics and the SHA-256 of its file
    config.toml          the configuration it was started from (when there was one)
    target.npz           the target (dfid.io NPZ)
    model.npz            the FIR model (taps, fs)
    identification.npz   the identification drive and response (when identified)
    target_drive.npz     the drive that makes the target exactly (a bench's service target)
    compare-lms.npz      models identified beside the model, for the report
    runs/run-0003.npz    per rig run: drive and response (the error is target - response)

Every file is written atomically (:func:`dfid.io.atomic_write`: temporary file, fsync,
rename, folder fsync), a run's file before the manifest that lists it, so whatever moment a
process dies at, the folder holds complete runs only: a run is complete when the manifest
lists it and its file's hash matches. Nothing is ever unpickled.

Resuming replays the recorded runs through the method (no rig run: the recorded responses
stand in for the rig, and each recorded drive must come out again bit for bit), which rebuilds
the method's state exactly, then carries on with the rig from the first run not recorded; a
run that was cut off is redone.
"""

from __future__ import annotations

import datetime
import hashlib
import io as _io
import json
import os
import signal
from collections.abc import Callable
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from . import threads
from ._arrays import as_signal
from .exceptions import DfidError, FileFormatError, ParameterError, SessionError, ShapeError
from .io import TimeHistory, atomic_write, read_arrays, read_npz, write_npz
from .limits import DriveLimits, ResponseLimits, intersect
from .metrics import Criterion, TargetMetrics
from .models import FirModel
from .replicate import ReplicationResult, replicate
from .rig import Rig, StandIn

__all__ = ["ReplayRig", "Session", "run", "stop_on_interrupt"]

FORMAT = "dfid-session"
VERSION = 1


def _limits_record(limits: DriveLimits | None) -> dict | None:
    """A rig's drive limits as JSON (per-channel lists or scalars; None for unlimited)."""
    if not isinstance(limits, DriveLimits):
        return None
    out = {}
    for key in ("min", "max", "max_rate", "max_rms"):
        value = getattr(limits, key)
        out[key] = None if value is None else np.asarray(value, dtype=float).tolist()
    return out


def _read_manifest(path: Path) -> dict:
    """The manifest of the session in ``path``, checked for its format."""
    if not path.is_dir():
        raise SessionError(
            f"{path} does not exist"
            if not path.exists()
            else f"{path} is a file, not a session folder"
        )
    try:
        manifest = json.loads((path / "manifest.json").read_text())
    except FileNotFoundError:
        raise SessionError(f"{path} holds no session (no manifest.json)") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise SessionError(f"{path}/manifest.json is damaged: {exc}") from None
    if (
        not isinstance(manifest, dict)
        or manifest.get("format") != FORMAT
        or not isinstance(manifest.get("version", 0), int)
        or manifest.get("version", 0) > VERSION
        or not isinstance(manifest.get("runs"), list)
        or not isinstance(manifest.get("files"), dict)
    ):
        raise SessionError(f"{path} is not a dfid session this version can read")
    problem = _manifest_problem(manifest)
    if problem:
        raise SessionError(f"{path}/manifest.json is damaged: {problem}")
    return manifest


_HEX = frozenset("0123456789abcdef")


def _number(v: object) -> bool:
    """A JSON number, or a non-finite one as :func:`_jsonable` spells it."""
    return (isinstance(v, (int, float)) and not isinstance(v, bool)) or v in ("nan", "inf", "-inf")


def _numbers(v: object, count: int | None = None) -> bool:
    return isinstance(v, list) and all(map(_number, v)) and (count is None or len(v) == count)


def _manifest_problem(m: dict) -> str | None:
    """What in a manifest a reader would trip on (a key missing or of another type), or
    None: a manifest edited by hand, or damaged, is refused in one line, never with a
    KeyError halfway through a report, an export or a resume."""
    channels = {}
    for side in ("inputs", "outputs"):
        spec = m.get(side)
        names, units = (spec.get("names"), spec.get("units")) if isinstance(spec, dict) else (0, 0)
        if not (
            isinstance(names, list)
            and isinstance(units, list)
            and names
            and len(names) == len(units)
            and all(isinstance(t, str) for t in names + units)
        ):
            return f"{side} must hold as many names as units (text), at least one"
        channels[side] = len(names)
    fs = m.get("fs")
    if not (isinstance(fs, (int, float)) and not isinstance(fs, bool) and 0 < fs < float("inf")):
        return f"fs must be a positive number, got {fs!r}"
    checks = (
        ("config", dict),
        ("status", str),
        ("message", str),
        ("compared", dict),
        ("comparisons", dict),
        ("acquisitions_before_runs", int),
    )
    for key, kind in checks:
        v = m.get(key)
        if key in m and (not isinstance(v, kind) or isinstance(v, bool)):
            return f"{key} must be a {kind.__name__}"
    for key in ("config", "config_dir", "status", "message"):
        if key not in m:
            return f"{key} is missing"
    if not isinstance(m["config_dir"], (str, type(None))):  # None: made without a file
        return "config_dir must be a folder's path"
    from .schema import ConfigError, validate

    try:  # what report, export and resume read, as the campaign file gave it
        if m["config"]:  # a session made from the API, without a campaign file, has none
            validate(_from_json(m["config"]), "its configuration")
    except ConfigError as exc:
        return str(exc)
    for name, digest in m["files"].items():
        if not (isinstance(digest, str) and len(digest) == 64 and set(digest) <= _HEX):
            return f"files: {name!r} has no SHA-256"
    for key in ("compared", "comparisons"):
        if not all(isinstance(v, str) for v in m.get(key, {}).values()):
            return f"{key} must name files and folders"
    limits = m.get("rig_limits")
    if limits is not None and not (
        isinstance(limits, dict)
        and all(v is None or _number(v) or _numbers(v) for v in limits.values())
    ):
        return "rig_limits must be numbers or lists of numbers"
    for key in ("relaxations", "amendments"):
        if not isinstance(m.get(key, []), list) or not all(
            isinstance(r, dict) for r in m.get(key, [])
        ):
            return f"{key} must be a list of records"
    for i, r in enumerate(m["runs"]):
        problem = _run_problem(r, i, channels["outputs"])
        if problem:
            return f"run {i}: {problem}"
    return None


def _run_problem(r: object, index: int, outputs: int) -> str | None:
    if not isinstance(r, dict):
        return "not a record"
    if r.get("run") != index or isinstance(r.get("run"), bool):
        return f"its number is {r.get('run')!r}, not {index}"
    digest = r.get("sha256")
    if not isinstance(r.get("file"), str) or not (
        isinstance(digest, str) and len(digest) == 64 and set(digest) <= _HEX
    ):
        return "no file and SHA-256"
    for key in ("accepted", "clipped", "aborted"):
        if not isinstance(r.get(key, False), bool):
            return f"{key} must be true or false"
    level = r.get("level", 1.0)
    if not (isinstance(level, (int, float)) and not isinstance(level, bool) and 0 < level <= 1):
        return f"level must be in (0, 1], got {level!r}"
    metrics = r.get("metrics")
    if not isinstance(metrics, dict) or not _numbers(metrics.get("nee_db"), outputs):
        return f"metrics.nee_db must hold {outputs} numbers"
    if not all(_numbers(v, outputs) for v in metrics.values()):
        return f"every metric must hold {outputs} numbers"
    acceptance = r.get("acceptance", {})
    if not isinstance(acceptance, dict) or not all(map(_number, acceptance.values())):
        return "acceptance must hold numbers"
    for key in ("response_events", "reach"):
        if not isinstance(r.get(key, []), list):
            return f"{key} must be a list"
    for key in ("gate", "judged"):
        if not isinstance(r.get(key, {}), dict):
            return f"{key} must be a record"
    return None


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def _npz_bytes(**arrays: object) -> bytes:
    buf = _io.BytesIO()
    np.savez(buf, **arrays)  # type: ignore[arg-type]
    return buf.getvalue()


def _jsonable(value):
    if isinstance(value, dict):
        return {k: _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return [_jsonable(v) for v in value.tolist()]
    if isinstance(value, (np.floating, float)):
        v = float(value)
        return v if np.isfinite(v) else str(v)
    if isinstance(value, (np.integer, np.bool_)):
        return value.item()
    return value


def _from_json(value):
    """:func:`_jsonable`'s non-finite floats ("inf", "-inf", "nan") as floats again."""
    if isinstance(value, dict):
        return {k: _from_json(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_from_json(v) for v in value]
    return float(value) if value in ("inf", "-inf", "nan") else value


def open_lock(path: Path) -> int:
    """A descriptor of the lock file ``path``, created if missing, never through a
    symbolic link (that would create a file wherever a folder someone sent points).

    Raises
    ------
    SessionError
        ``path`` is a symbolic link.
    """
    try:
        return os.open(path, os.O_RDWR | os.O_CREAT | getattr(os, "O_NOFOLLOW", 0), 0o644)
    except OSError:
        if path.is_symlink():
            raise SessionError(f"{path} is a symbolic link; dfid never follows one") from None
        raise


def _try_lock(fd: int) -> bool:
    """Take an exclusive, non-blocking lock on ``fd``; the OS drops it when the process dies."""
    try:
        import fcntl
    except ImportError:  # Windows
        import msvcrt

        try:
            msvcrt.locking(fd, msvcrt.LK_NBLCK, 1)  # type: ignore[attr-defined]
        except OSError:
            return False
        return True
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        return False
    return True


class Session:
    """A session folder (see the module docstring). Make one with :meth:`create`, open an
    existing one with :meth:`open`.

    Parameters
    ----------
    path : path
    manifest : dict
    """

    def __init__(self, path: Path, manifest: dict) -> None:
        self.path = Path(path)
        self.manifest = manifest

    # --- creating and opening ------------------------------------------------------------

    @classmethod
    def create(
        cls,
        path: str | os.PathLike,
        *,
        rig: Rig,
        target: TimeHistory,
        model: FirModel,
        config: dict | None = None,
        config_text: str | None = None,
        config_dir: str | os.PathLike | None = None,
        acquisitions: int = 0,
        identification: tuple[np.ndarray, np.ndarray] | None = None,
        target_drive: np.ndarray | None = None,
        compared: dict[str, FirModel] | None = None,
    ) -> Session:
        """Start a session in ``path`` (created; it must not hold a session already).

        Parameters
        ----------
        path : path
        rig : Rig
            Its channel names and units are recorded.
        target : TimeHistory
        model : FirModel
        config : dict, optional
            The parsed configuration, stored in the manifest.
        config_text : str, optional
            The configuration file as written, stored as ``config.toml``.
        config_dir : path, optional
            Where the configuration's relative paths start (for resuming).
        acquisitions : int
            Rig acquisitions made before the first run (identification), so a resumed
            simulated rig draws the same noise.
        identification : (ndarray, ndarray), optional
            The identification drive and response, kept for the report's FRF and coherence.
        target_drive : ndarray, shape (samples, n_inputs), optional
            The drive that makes the target exactly, where it is known (to validate models).
        compared : dict of str to FirModel, optional
            Models identified beside ``model`` by other methods, for the report.

        Returns
        -------
        Session
        """
        path = Path(path)
        if (path / "manifest.json").exists():
            raise SessionError(f"{path} already holds a session; resume it or choose another")
        (path / "runs").mkdir(parents=True, exist_ok=True)
        write_npz(path / "target.npz", target)
        atomic_write(path / "model.npz", model.npz(histories=False))
        if config_text is not None:
            atomic_write(path / "config.toml", config_text.encode())
        files = ["target.npz", "model.npz"]
        if identification is not None:
            drive, response = identification
            atomic_write(path / "identification.npz", _npz_bytes(drive=drive, response=response))
            files.append("identification.npz")
        if target_drive is not None:
            atomic_write(path / "target_drive.npz", _npz_bytes(drive=target_drive))
            files.append("target_drive.npz")
        labels: dict[str, str] = {}
        for label, other in (compared or {}).items():
            name = f"compare-{len(labels)}.npz"
            atomic_write(path / name, other.npz())
            files.append(name)
            labels[label] = name
        manifest = {
            "format": FORMAT,
            "version": VERSION,
            "dfid": _version(),
            "created": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
            "config": _jsonable(config or {}),
            "config_dir": None if config_dir is None else str(Path(config_dir).resolve()),
            "fs": float(rig.fs),
            "inputs": {"names": list(rig.input_names), "units": list(rig.input_units)},
            "outputs": {"names": list(rig.output_names), "units": list(rig.output_units)},
            "files": {name: _sha256(path / name) for name in files},
            "compared": labels,
            "acquisitions_before_runs": int(acquisitions),
            "rig_limits": _limits_record(getattr(rig, "limits", None)),
            "status": "running",
            "message": "",
            "runs": [],
        }
        session = cls(path, manifest)
        session._save_manifest()
        return session

    @classmethod
    def open(cls, path: str | os.PathLike) -> Session:
        """Open a session read-only and verify every file it lists.

        Safe while another process runs the session: it reads, never deletes.

        Parameters
        ----------
        path : path

        Returns
        -------
        Session

        Raises
        ------
        SessionError
            Not a session, a newer format, or a listed file is missing or damaged.
        """
        path = Path(path)
        session = cls(path, _read_manifest(path))
        manifest = session.manifest
        for name, digest in manifest["files"].items():
            session._verify(name, digest)
        for rec in manifest["runs"]:
            session._verify(rec["file"], rec["sha256"])
        return session

    @classmethod
    def discard(cls, path: str | os.PathLike, *, recorded_runs: bool = False) -> bool:
        """Delete the session in ``path`` (its files only), if it has no recorded run: then
        nothing is lost, since it holds only what its next start rebuilds.

        Parameters
        ----------
        path : path
        recorded_runs : bool
            Delete it even with recorded runs (the demo replacing its own session).

        Returns
        -------
        bool
            Whether there was one to delete.

        Raises
        ------
        SessionError
            The session has recorded runs (resume it), another process holds it, or the
            folder holds something that is not a session.
        """
        path = Path(path)
        if not (path / "manifest.json").exists():
            return False
        try:
            manifest = json.loads((path / "manifest.json").read_text())
        except json.JSONDecodeError as exc:
            raise SessionError(f"{path}/manifest.json is damaged: {exc}") from None
        if manifest.get("format") != FORMAT:
            raise SessionError(f"{path} holds a manifest.json that is not a dfid session's")
        if manifest.get("runs") and not recorded_runs:
            raise SessionError(
                f"{path} already holds a session with {len(manifest['runs'])} recorded runs; "
                f"go on with: dfid resume {path} (or choose another folder)"
            )
        session = cls(path, manifest)
        with session.writing():
            (path / "manifest.json").unlink()  # first: from here on it is no session
            names = [*manifest.get("files", {}), "config.toml"]
            names += [rec.get("file", "") for rec in manifest.get("runs", [])]
            root = path.resolve()
            for name in names:
                f = (path / name).resolve()
                if f.parent in (root, root / "runs"):  # never outside, whatever it lists
                    f.unlink(missing_ok=True)
        (path / ".lock").unlink(missing_ok=True)
        for folder in (path / "runs", path):  # left only if something else is in them
            if folder.is_dir() and not any(folder.iterdir()):
                folder.rmdir()
        return True

    @contextmanager
    def writing(self):
        """Hold the session's write lock, after clearing what a crashed writer left.

        Temporary files and run files the manifest does not list (written, but the process
        died before listing them) are deleted. The lock is an ``flock`` on ``.lock``, which
        the kernel releases when its holder dies, even by SIGKILL (``msvcrt.locking`` on
        Windows).

        Raises
        ------
        SessionError
            Another process holds the lock.
        """
        fd = open_lock(self.path / ".lock")
        try:
            if not _try_lock(fd):
                raise SessionError(f"another process is running the session {self.path}")
            # What another writer recorded since this object read the manifest is kept:
            # read it again under the lock, before deleting anything.
            self.manifest = _read_manifest(self.path)
            runs_dir = self.path / "runs"
            if runs_dir.is_symlink():
                raise SessionError(f"{runs_dir} is a symbolic link; a session never holds one")
            listed = {rec["file"] for rec in self.runs}
            for stray in [*self.path.glob(".*.tmp"), *(self.path / "runs").glob(".*.tmp")]:
                stray.unlink()
            for orphan in (self.path / "runs").glob("run-*.npz"):
                if f"runs/{orphan.name}" not in listed:
                    orphan.unlink()
            yield self
        finally:
            os.close(fd)

    def _inside(self, name: object) -> Path:
        """``name`` (from the manifest) as a file of this folder: refused if it leaves the
        folder or passes through a symbolic link (a session someone sent must not make dfid
        read or delete anything else)."""
        if not isinstance(name, str) or not name or Path(name).is_absolute():
            raise SessionError(
                f"{self.path}: the manifest lists {name!r}, not a file of the session"
            )
        parts = Path(name).parts
        if ".." in parts or len(parts) > 2 or (len(parts) == 2 and parts[0] != "runs"):
            raise SessionError(f"{self.path}: the manifest lists {name!r}, outside the session")
        f = self.path / name
        for link in (f, f.parent):
            if link.is_symlink():
                raise SessionError(
                    f"{self.path}: {link} is a symbolic link; a session never holds one"
                )
        return f

    def _verify(self, name: str, digest: str) -> None:
        f = self._inside(name)
        if not f.is_file():
            raise SessionError(f"{f} is listed in the manifest but missing")
        if _sha256(f) != digest:
            raise SessionError(f"{f} does not match its checksum: the session is damaged")

    def _save_manifest(self) -> None:
        payload = json.dumps(self.manifest, indent=1, allow_nan=False).encode()
        atomic_write(self.path / "manifest.json", payload)

    # --- contents ------------------------------------------------------------------------

    @property
    def runs(self) -> list[dict]:
        """The completed runs' records, in order."""
        return self.manifest["runs"]

    @property
    def fs(self) -> float:
        return float(self.manifest["fs"])

    def _listed(self, name: str) -> Path:
        """``name`` as a file the manifest lists (and :meth:`open` checked), of this folder."""
        listed = set(self.manifest["files"]) | {r["file"] for r in self.runs}
        if name not in listed:
            raise SessionError(f"{self.path}: {name} is not listed in its manifest")
        return self._inside(name)

    def _arrays(
        self, name: str, keys: tuple[str, ...], optional: tuple[str, ...] = ()
    ) -> dict[str, np.ndarray]:
        """The arrays ``keys`` (and those of ``optional`` it holds) of the listed NPZ file
        ``name``, read bounded, never unpickled."""
        try:
            return read_arrays(self._listed(name), keys, optional=optional)
        except FileFormatError as exc:
            raise SessionError(f"{self.path}: damaged: {exc}") from None

    def _model(self, name: str) -> FirModel:
        """The FIR model in the listed NPZ file ``name``."""
        try:
            return FirModel.read_npz(self._listed(name))
        except (FileFormatError, ShapeError, ParameterError) as exc:
            raise SessionError(f"{self.path}: damaged: {exc}") from None

    def target(self) -> TimeHistory:
        """The target."""
        try:
            return read_npz(self._listed("target.npz"))
        except FileFormatError as exc:
            raise SessionError(f"{self.path}: damaged: {exc}") from None

    def model(self) -> FirModel:
        """The FIR model."""
        return self._model("model.npz")

    def target_drive(self) -> np.ndarray | None:
        """The drive that makes the target exactly, when the session knows it."""
        if "target_drive.npz" not in self.manifest["files"]:
            return None
        return self._arrays("target_drive.npz", ("drive",))["drive"]

    def compared(self) -> dict[str, FirModel]:
        """The models identified beside the session's model, by label."""
        out = {}
        for label, name in self.manifest.get("compared", {}).items():
            out[label] = self._model(name)
        return out

    def identification(self) -> tuple[np.ndarray, np.ndarray] | None:
        """The identification drive and response, when the session keeps them."""
        if "identification.npz" not in self.manifest["files"]:
            return None
        z = self._arrays("identification.npz", ("drive", "response"))
        return z["drive"], z["response"]

    def load_run(self, index: int, *, error: bool = True) -> dict[str, np.ndarray]:
        """``drive``, ``response`` and ``error`` (target minus response) of run ``index``.

        Parameters
        ----------
        index : int
        error : bool
            Also derive the error (reads the target); a replay needs only the record.
        """
        rec = self.runs[index]
        run = self._arrays(rec["file"], ("drive", "response"))
        if error:
            run["error"] = self.target().data - run["response"]
        return run

    def verify_run(self, index: int) -> float:
        """Check that run ``index``'s file is what was measured, and return its worst NEE
        (dB, recomputed from the file).

        A run file (and its checksum in the manifest) can be edited: its response must
        give the NEE the manifest recorded when it was measured, and its drive must be one
        the model relates to that response (their least-squares gain through the model
        within ±20 dB; no model of a real rig misses by 10×).

        Parameters
        ----------
        index : int

        Raises
        ------
        SessionError
            The file disagrees with its record, or its drive with its response.
        """
        from .gate import gains_of
        from .metrics import nee_db

        run = self.load_run(index, error=False)
        recorded = np.asarray(self.runs[index]["metrics"]["nee_db"], dtype=float)
        target = self.target().data
        scored = run["response"] / float(self.runs[index].get("level", 1.0))  # as recorded
        now = nee_db(target - scored, target)
        if recorded.shape != now.shape or not np.allclose(now, recorded, atol=0.01):
            raise SessionError(
                f"{self.path}: run {index}'s file gives an NEE of {np.round(now, 2)} dB, its "
                f"record {np.round(recorded, 2)}: the file was changed after it was measured"
            )
        if np.any(run["drive"]):
            gains = gains_of(run["response"], self.model().simulate(run["drive"]), 1.0)
            known = gains[np.isfinite(gains)]
            if known.size and np.any((known < 0.1) | (known > 10.0)):
                raise SessionError(
                    f"{self.path}: run {index}'s drive is {np.round(known, 3)} times what its "
                    "response says through the model: the file was changed after it was measured"
                )
        return float(now.max())

    def best_run(self) -> int:
        """The index of the last accepted run (the drive a rig should play)."""
        accepted = [r["run"] for r in self.runs if r["accepted"]]
        if not accepted:
            raise SessionError(f"{self.path} has no completed run yet")
        return accepted[-1]

    def exportable_run(self) -> int:
        """:meth:`best_run`, refusing run 0 (it plays the initial, zero drive, which no one
        means to export) and a run of a level ramp below full level.

        Raises
        ------
        SessionError
            No run after the first was accepted, or the best is a ramp run.
        """
        best = self.best_run()
        level = float(self.runs[best].get("level", 1.0))
        if best and level < 1.0:
            raise SessionError(
                f"{self.path}: the best run, {best}, is a ramp run at {level:g} of full level; "
                "go on with `dfid resume` until a full-level run is accepted, or pick a run "
                "with --run"
            )
        if best == 0:
            raise SessionError(
                f"{self.path} has no accepted run after run 0 (the zero drive): nothing to "
                f"export; status {self.manifest['status']}: {self.manifest['message']}"
            )
        return best

    def limits(self) -> list[DriveLimits]:
        """The drive limits the session's drives must respect: the rig's own (recorded when
        the session started) and its configuration's ``[limits]``."""
        out = []
        for spec in (self.manifest.get("rig_limits"), self.manifest["config"].get("limits")):
            if spec:
                given = {k: v for k, v in spec.items() if k != "clip" and v is not None}
                if given:
                    try:
                        out.append(DriveLimits(**given))
                    except (TypeError, ValueError) as exc:
                        raise SessionError(f"{self.path}: its limits are damaged ({exc})") from None
        return out

    def drive(self, index: int | None = None) -> TimeHistory:
        """A run's drive (default :meth:`best_run`) with the rig's input names and units.

        Parameters
        ----------
        index : int, optional
        """
        i = self.best_run() if index is None else int(index)
        if not 0 <= i < len(self.runs):
            raise SessionError(f"run {i} is not in the session (0..{len(self.runs) - 1})")
        ins = self.manifest["inputs"]
        drive = self.load_run(i, error=False)["drive"]
        return TimeHistory(drive, self.fs, ins["names"], ins["units"])

    def record(self, run: int, info: dict, target: np.ndarray, band=None) -> None:
        """Write run ``run`` and list it in the manifest (in that order).

        Parameters
        ----------
        run : int
            Must be the next index.
        info : dict
            As :func:`dfid.replicate` gives its callback: ``drive``, ``response``,
            ``accepted``, ``nee_db``.
        target : ndarray, shape (samples, n_outputs)
        band : (float, float), optional
            For the spectral metrics.
        """
        if run != len(self.runs):
            raise SessionError(f"run {run} recorded out of order (expected {len(self.runs)})")
        drive, response = info["drive"], info["response"]
        # A ramp run is scored as its level's target: the response scaled up to full level.
        level = info.get("level", 1.0)
        scored = response if level == 1.0 else response / level
        name = f"runs/run-{run:04d}.npz"

        def save() -> str:
            atomic_write(self.path / name, lambda fh: np.savez(fh, drive=drive, response=response))
            return _sha256(self.path / name)

        # The file is written and hashed (disk and hashing) while the run is scored.
        with threads.alongside(save) as saved:
            scoring = self.scoring(target, band)
            metrics, acceptance = scoring.score(scored)
            judged = scoring.judged()
        digest = saved.result()
        self.runs.append(
            {
                "run": run,
                "file": name,
                "sha256": digest,
                "accepted": bool(info["accepted"]),
                "clipped": bool(info.get("clipped", False)),
                "aborted": bool(info.get("aborted", False)),
                "level": float(level),
                **({"retries": info["retries"]} if "retries" in info else {}),
                **({"gate": _jsonable(info["gate"])} if info.get("gate") else {}),
                **({"reach": list(info["reach"])} if info.get("reach") else {}),
                "response_events": _jsonable(info.get("response_events", [])),
                "metrics": _jsonable(metrics),
                "acceptance": _jsonable(acceptance),
                "judged": _jsonable(judged),
            }
        )
        self._save_manifest()

    def scoring(self, target: np.ndarray, band=None) -> TargetMetrics:
        """The target's side of every run's metrics, computed once (and again only for
        another target or band).

        Parameters
        ----------
        target : ndarray, shape (samples, n_outputs)
        band : (float, float), optional
        """
        scoring = self.__dict__.get("_scoring")
        if scoring is None or scoring.target_given is not target or scoring.band != band:
            scoring = self._scoring = TargetMetrics(target, self.fs, band=band)
        return scoring

    def fail(self, reason: str, *, status: str = "failed") -> None:
        """Record that the campaign stopped on an error (resumable from its last run).

        Parameters
        ----------
        reason : str
        status : str
            ``"failed"``, or ``"stopped"`` for an operator's interrupt.
        """
        self.manifest["status"] = status
        self.manifest["message"] = reason
        self._save_manifest()

    def add_comparison(self, label: str, folder: str) -> None:
        """List a session made for comparison (a folder inside this one) for the report.

        Parameters
        ----------
        label : str
            Its method's name.
        folder : str
            Relative to this session's folder.
        """
        with self.writing():
            self.manifest.setdefault("comparisons", {})[label] = folder
            self._save_manifest()

    def comparisons(self) -> dict[str, Session]:
        """The sessions listed by :meth:`add_comparison`, opened, by label."""
        out = {}
        for label, folder in self.manifest.get("comparisons", {}).items():
            path = self.path / str(folder)
            # A folder of this one, named plainly: a session someone sent names nothing else.
            if (
                not isinstance(folder, str)
                or Path(folder).name != folder
                or folder in ("", ".", "..")
            ):
                raise SessionError(
                    f"{self.path}: comparison {label!r} names {folder!r}, "
                    "not a folder of the session"
                )
            if path.is_symlink():
                raise SessionError(f"{path} is a symbolic link; a session never holds one")
            out[label] = Session.open(path)
        return out

    def amend(self, record: dict, config: dict, text: str, config_dir: os.PathLike) -> None:
        """Replace the configuration for the runs to come, recording the change.

        Parameters
        ----------
        record : dict
            What changed (kept in ``amendments``).
        config : dict
            The new configuration.
        text : str
            Its file's text, kept as ``config.toml``.
        config_dir : path
            Where its relative paths start.
        """
        with self.writing():
            atomic_write(self.path / "config.toml", text.encode())
            self.manifest.setdefault("amendments", []).append(_jsonable(record))
            self.manifest["config"] = _jsonable(config)
            self.manifest["config_dir"] = str(Path(config_dir).resolve())
            self._save_manifest()

    def finish(self, result: ReplicationResult, stopped: bool) -> None:
        """Record how the replication ended.

        Parameters
        ----------
        result : ReplicationResult
        stopped : bool
            The operator stopped it (status "stopped", resumable).
        """
        self.manifest["status"] = (
            "stopped" if stopped else "aborted" if result.status == 4 else "finished"
        )
        self.manifest["message"] = result.message
        self.manifest["relaxations"] = _jsonable(result.relaxations)
        self._save_manifest()


class ReplayRig(StandIn):
    """Stands in for ``rig`` while a session's recorded runs are replayed.

    Returns the recorded responses for the first runs, checking that each drive asked for is
    the recorded one bit for bit, then plays on ``rig``.

    Parameters
    ----------
    rig : Rig
    session : Session
    """

    def __init__(self, rig: Rig, session: Session) -> None:
        self.rig = rig
        self.session = session
        self.played = 0
        self.last_retries: int | None = None  # a DAQ's re-acquisitions of the last run
        super().__init__(rig)

    @property
    def replaying(self) -> bool:
        """Whether the next run returns a recorded response (one that passed the
        measurement gate when it was measured: it is not checked, nor acquired, again)."""
        return self.played < len(self.session.runs)

    def run(self, drive: object) -> np.ndarray:
        """The recorded response while there is one, else the rig's.

        Parameters
        ----------
        drive : array_like, shape (samples, n_inputs)
        """
        i = self.played
        self.played += 1
        u = as_signal(drive, "drive", self.n_inputs)
        if i < len(self.session.runs):
            rec = self.session.load_run(i, error=False)
            if not np.array_equal(u, rec["drive"]):
                raise SessionError(
                    f"replaying run {i}, the method asked for another drive than the one "
                    "recorded: the method or its configuration changed, so the session cannot "
                    "be resumed exactly"
                )
            return rec["response"]
        if hasattr(self.rig, "acquisitions"):
            # Each run is one acquisition, and each the gate made again one more.
            again = sum(r.get("gate", {}).get("retries", 0) for r in self.session.runs[:i])
            self.rig.acquisitions = self.session.manifest["acquisitions_before_runs"] + i + again
        y = self.rig.run(u)
        self.last_retries = getattr(self.rig, "last_retries", None)
        return y


def _version() -> str:
    from . import __version__

    return __version__


@contextmanager
def stop_on_interrupt(notice: Callable[[], None] | None = None):
    """While active, the first Ctrl-C asks to stop after the current run (yields a list that
    becomes non-empty); a second one interrupts at once. A process that ignores SIGINT (a
    job a non-interactive shell started in the background) goes on ignoring it, as Python
    itself does.

    Parameters
    ----------
    notice : callable, optional
        Called on the first Ctrl-C, e.g. to say what it does.
    """
    requests: list[int] = []
    previous = signal.getsignal(signal.SIGINT)
    if previous is signal.SIG_IGN:
        yield requests
        return

    def handler(signum, frame):
        if requests:
            signal.signal(signal.SIGINT, previous)
            raise KeyboardInterrupt
        requests.append(signum)
        if notice is not None:
            notice()

    try:
        signal.signal(signal.SIGINT, handler)
    except ValueError:  # not the main thread: leave Ctrl-C alone
        yield requests
        return
    try:
        yield requests
    finally:
        signal.signal(signal.SIGINT, previous)


class _ScoringAlongside:
    """``method``, whose ``start`` builds the session's target metrics alongside itself:
    the first run's scores then wait for neither."""

    def __init__(self, method, prepare: Callable[[], object]) -> None:
        self._method = method
        self._prepare = prepare

    def __getattr__(self, name: str):
        return getattr(self._method, name)

    def start(self, *args: object, **kwargs: object) -> None:
        with threads.alongside(self._prepare) as prepared:
            self._method.start(*args, **kwargs)
        prepared.result()


def run(
    session: Session,
    rig: Rig,
    method,
    *,
    iterations: int,
    limits: DriveLimits | None = None,
    clip: bool | str = "updates",
    response_limits: ResponseLimits | None = None,
    stop: Criterion | None = None,
    on_run: Callable[[int, dict], None] | None = None,
    stop_requested: list | None = None,
    **options,
) -> ReplicationResult:
    """Replicate the session's target on ``rig``, recording every run; resumes where the
    session stopped. Holds the session's write lock (:meth:`Session.writing`) throughout.

    Parameters
    ----------
    session : Session
    rig : Rig
    method : Method
        A fresh method over the session's model, configured as when the session started.
    iterations : int
        Rig runs in total, the recorded ones included.
    limits : DriveLimits, optional
    clip : {"updates", True, False}
        See :func:`dfid.replicate`.
    response_limits : ResponseLimits, optional
        A recorded run that aborted stays rejected on replay, whatever these levels are
        now (raise them in ``[response_limits]`` to go on).
    stop : Criterion, optional
    on_run : callable, optional
        ``on_run(run, info)`` after each new run is recorded (progress display).
    stop_requested : list, optional
        Stop after the current run once this list is non-empty (see
        :func:`stop_on_interrupt`).
    **options
        Passed to :func:`dfid.replicate` (``tol_db``, ``slices``, ...).

    Returns
    -------
    ReplicationResult
    """
    ramp = options.pop("ramp", None)
    amended = session.manifest.get("amendments", [])
    with session.writing():
        # Everything from the manifest is read under the lock (writing() reads it afresh):
        # a run another process recorded meanwhile is replayed, never deleted or redone.
        if session.manifest.get("amendments", []) != amended:
            raise SessionError(
                f"{session.path} was amended by another process while this one waited "
                "(its [limits] or budget may have changed): run dfid resume again"
            )
        # The limits the session holds now are kept whatever the caller passed.
        limits = intersect(limits, *session.limits(), channels=rig.n_inputs)
        target = session.target()
        recorded = len(session.runs)
        replay = ReplayRig(rig, session)
        # The recorded runs replay at the levels they were played at; a changed ramp
        # applies to the runs to come.
        done = [float(r.get("level", 1.0)) for r in session.runs[1:]]
        schedule = list(ramp or [])
        if done or schedule:
            options["ramp"] = done + schedule[len(done) :]

        def callback(run_index: int, info: dict) -> bool:
            if run_index >= recorded:
                if replay.last_retries is not None:
                    info = {**info, "retries": int(replay.last_retries)}
                session.record(run_index, info, target.data)
                if on_run is not None:
                    on_run(run_index, info)
            return bool(stop_requested)

        try:
            result = replicate(
                replay,
                target.data,
                _ScoringAlongside(method, lambda: session.scoring(target.data))
                if callable(getattr(method, "start", None))
                else method,
                iterations,
                limits=limits,
                clip=clip,
                response_limits=response_limits,
                reject=[r["run"] for r in session.runs if r.get("aborted")],
                stop=stop,
                callback=callback,
                **options,
            )
        except KeyboardInterrupt:
            session.fail("interrupted", status="stopped")
            raise
        except OSError as exc:
            # A full disk, a lost network share: what is recorded stays resumable ("stopped");
            # a rig's own error (DaqError) fails the campaign as any other.
            status = "failed" if isinstance(exc, DfidError) else "stopped"
            try:
                session.fail(f"{type(exc).__name__}: {exc}", status=status)
            except OSError:
                pass  # the manifest cannot be written either; it still lists every run
            raise
        except Exception as exc:
            session.fail(f"{type(exc).__name__}: {exc}")
            raise
        session.finish(result, stopped=result.status == 3)
    return result
