"""The session store: a folder of checked files (the target, the model, the runs), its
manifest, and the lock that lets one process write it at a time."""

from __future__ import annotations

import datetime
import hashlib
import io as _io
import json
import os
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from ... import threads
from ...exceptions import FileFormatError, ParameterError, SessionError, ShapeError
from ...io import TimeHistory, atomic_write, read_arrays, read_npz, write_npz
from ...limits import DriveLimits
from ...metrics import TargetMetrics
from ...models import FirModel
from ...replicate import ReplicationResult
from ...rig import Rig
from .manifest import FORMAT, VERSION, _jsonable, _limits_record, _read_manifest, _version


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
        from ...gate import gains_of
        from ...metrics import nee_db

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
