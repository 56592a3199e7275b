"""Replication sessions on disk that lose nothing.

A session folder holds::

    manifest.json        what is in the folder: configuration, channels, status, every
                         completed run with its metrics and the SHA-256 of its file
    config.toml          the configuration it was started from (when there was one)
    target.npz           the target (dfid.io NPZ)
    model.npz            the FIR model (taps, fs)
    identification.npz   the identification drive and response (when identified)
    target_drive.npz     the drive that makes the target exactly (a bench's service target)
    initial_drive.npz    the drive run 0 plays, when it is not zeros ([run] drive)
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

from .store import Session

__all__ = ["Session"]
