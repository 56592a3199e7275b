"""The session store: a session folder written, a run's file before the manifest that lists
it, under the lock that lets one process write it at a time."""

from __future__ import annotations

import datetime
import json
import os
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from ... import threads
from ...exceptions import SessionError
from ...io import TimeHistory, atomic_write, write_npz
from ...metrics import TargetMetrics
from ...models import FirModel
from ...replicate import ReplicationResult
from ...rig import Rig
from .files import npz_bytes, open_lock, sha256, try_lock
from .manifest import FORMAT, VERSION, _jsonable, _limits_record, _read_manifest, _version
from .reading import SessionFolder


class Session(SessionFolder):
    """A session folder (see the package docstring) that this process writes. Make one with
    :meth:`create`, open an existing one with :meth:`open`.

    Parameters
    ----------
    path : path
    manifest : dict
    """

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
        initial_drive: np.ndarray | None = None,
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
        initial_drive : ndarray, shape (samples, n_inputs), optional
            The drive run 0 plays (default zeros), kept so that a resumed session replays
            it whatever became of the file it came from.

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
            atomic_write(path / "identification.npz", npz_bytes(drive=drive, response=response))
            files.append("identification.npz")
        if target_drive is not None:
            atomic_write(path / "target_drive.npz", npz_bytes(drive=target_drive))
            files.append("target_drive.npz")
        if initial_drive is not None:
            atomic_write(path / "initial_drive.npz", npz_bytes(drive=initial_drive))
            files.append("initial_drive.npz")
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
            "files": {name: sha256(path / name) for name in files},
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
            if not try_lock(fd):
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

    def _save_manifest(self) -> None:
        payload = json.dumps(self.manifest, indent=1, allow_nan=False).encode()
        atomic_write(self.path / "manifest.json", payload)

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
            return sha256(self.path / name)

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
