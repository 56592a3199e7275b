"""A session folder read and checked: its manifest, every listed file verified against its
checksum, and the target, model and runs it holds, never unpickled and never read from
outside the folder."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Self

import numpy as np

from ...exceptions import FileFormatError, ParameterError, SessionError, ShapeError
from ...io import TimeHistory, read_arrays, read_npz
from ...limits import DriveLimits
from ...models import FirModel
from .files import sha256
from .manifest import _read_manifest


class SessionFolder:
    """A session folder, read only (:class:`dfid.campaign.Session` writes one). Open one
    with :meth:`open`.

    Parameters
    ----------
    path : path
    manifest : dict
    """

    def __init__(self, path: Path, manifest: dict) -> None:
        self.path = Path(path)
        self.manifest = manifest

    @classmethod
    def open(cls, path: str | os.PathLike) -> Self:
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
        if sha256(f) != digest:
            raise SessionError(f"{f} does not match its checksum: the session is damaged")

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

    def initial_drive(self) -> np.ndarray | None:
        """The drive run 0 plays, or None for zeros."""
        if "initial_drive.npz" not in self.manifest["files"]:
            return None
        return self._arrays("initial_drive.npz", ("drive",))["drive"]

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
        """:meth:`best_run`, refusing a run of a level ramp below full level, and run 0 when
        it played zeros (which no one means to export; a drive given with ``[run] drive``
        is one, such as an edited road's drive whose joins no update bettered).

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
        if best == 0 and self.initial_drive() is None:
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

    def comparisons(self) -> dict[str, Self]:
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
            out[label] = type(self).open(path)
        return out
