"""A programme played on its rig as one resumable schedule, every pass recorded and watched.

``DIR/play/passes.jsonl`` is the record, one JSON line per event, each written whole and
fsynced before the next step: ``{"pass": k, "started": ...}`` before pass ``k`` reaches the
rig, and ``{"pass": k, "done": ...}`` (the drive's checksum, its level, the response's RMS
and peak per channel, and what the monitor flagged) once it has. A pass counts as played
when its ``done`` line is in the record. Killed at any moment, ``dfid play`` again plays
exactly the passes not yet done, from the first: a pass cut off mid-play (``started``
without ``done``) is played again, and the record says it was cut off. A torn last line
(the process died while writing it) is dropped. One player at a time holds the folder.

The monitor compares each pass's response (its RMS and peak per channel, over its level)
with the first pass of the same event: a specimen that changes (a crack, a loose joint, a
worn bush) shows as a channel drifting from it, flagged beyond ``rms_change`` or
``peak_change``.
"""

from __future__ import annotations

import datetime
import json
import os
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from .. import io
from ..exceptions import SessionError
from ..rig import Rig
from . import build, schedule
from .session.files import open_lock, try_lock
from .spec import parse

__all__ = ["PEAK_CHANGE", "RMS_CHANGE", "Played", "play", "played", "report"]

#: A channel's RMS (over the pass's level) this far from the event's first pass is flagged.
RMS_CHANGE = 0.1
#: A channel's peak (over the pass's level) this far from the event's first pass is flagged.
PEAK_CHANGE = 0.2


class Played(list):
    """The record's ``done`` lines, in order, with the ``cut_off`` passes beside them."""

    cut_off: list[int]


def _count(n: int, what: str) -> str:
    return f"{n} {what}" if n == 1 else f"{n} {what}es" if what.endswith("s") else f"{n} {what}s"


def _now() -> str:
    return datetime.datetime.now(datetime.UTC).isoformat(timespec="milliseconds")


def played(folder: str | os.PathLike) -> Played:
    """The passes a programme folder's record says were played.

    Parameters
    ----------
    folder : path

    Returns
    -------
    Played
        The ``done`` lines in order; ``cut_off`` lists the passes started and not done.

    Raises
    ------
    SessionError
        The record is out of order (not the one a player writes).
    """
    path = Path(folder) / "play" / "passes.jsonl"
    done = Played()
    done.cut_off = []
    if not path.exists():
        return done
    started: int | None = None
    for line in path.read_bytes().split(b"\n"):
        try:
            entry = json.loads(line)
        except (UnicodeDecodeError, json.JSONDecodeError):
            continue  # a torn line: the process died writing it
        if not isinstance(entry, dict) or not isinstance(entry.get("pass"), int):
            raise SessionError(f"{path} holds a line that is not a pass's: {line[:80]!r}")
        k = entry["pass"]
        if k != len(done):
            raise SessionError(f"{path}: pass {k} is recorded where pass {len(done)} was due")
        if "started" in entry:
            if started is not None:
                done.cut_off.append(started)
            started = k
        elif "done" in entry:
            done.append(entry)
            started = None
    if started is not None:
        done.cut_off.append(started)
    return done


def _append(fd: int, entry: dict) -> None:
    """One whole line, on disk before the next step."""
    data = (json.dumps(entry, allow_nan=False) + "\n").encode()
    os.write(fd, data)
    os.fsync(fd)


def _rig(record: dict, allow_factory: bool) -> Rig:
    first = next(iter(record["events"].values()))  # any event's campaign has the rig
    campaign = {**record["campaign"], "target": {"file": first["target"]}}
    c = parse(campaign, "programme.json [campaign]", record["config_dir"])
    factory = getattr(c.rig, "factory", None)
    if factory and not allow_factory:
        raise SessionError(
            f"the programme's rig is built by code ({factory!r}): playing would import and "
            "run it, and a folder can name any code. Play only a programme you trust: "
            "--allow-factory"
        )
    return build.rig(c)


def play(
    folder: str | os.PathLike,
    *,
    rig: Rig | None = None,
    allow_factory: bool = False,
    wait: Callable[[float], None] = time.sleep,
    rms_change: float = RMS_CHANGE,
    peak_change: float = PEAK_CHANGE,
    say: Callable[[str], None] | None = None,
) -> Played:
    """Play the passes of the programme in ``folder`` not yet played, in order.

    Parameters
    ----------
    folder : path
        A folder ``dfid programme`` wrote.
    rig : Rig, optional
        What to play on; default the programme's ``[campaign]`` rig.
    allow_factory : bool
        Let a factory rig (code the programme names) be imported and run.
    wait : callable
        ``wait(seconds)`` for each pause (default ``time.sleep``).
    rms_change, peak_change : float
        The monitor's flags (shares of the event's first pass).
    say : callable, optional
        ``say(text)`` for a flagged pass and for what was resumed.

    Returns
    -------
    Played
        Every pass played so far (all of them, unless interrupted).

    Raises
    ------
    SessionError
        Not a programme folder, a drive changed since it was written, or another player
        holds the folder.
    DriveLimitError
        A pass's drive breaks the rig's limits (nothing over them is played).
    """
    folder = Path(folder)
    say = say or (lambda text: None)
    record = schedule.opened(folder)
    rig = rig if rig is not None else _rig(record, allow_factory)
    if (folder / "play").is_symlink():
        raise SessionError(f"{folder / 'play'} is a symbolic link; dfid never follows one")
    (folder / "play").mkdir(exist_ok=True)
    lock = open_lock(folder / "play" / ".lock")
    try:
        if not try_lock(lock):
            raise SessionError(f"another player is playing {folder}")
        done = played(folder)
        passes = record["passes"]
        if done or done.cut_off:
            say(
                f"resuming after {len(done)} of {len(passes)} passes"
                + (
                    f" (pass {done.cut_off[-1]} was cut off; it is played again)"
                    if len(done) in done.cut_off
                    else ""
                )
            )
        log = folder / "play" / "passes.jsonl"
        _drop_torn(log)
        fd = os.open(
            log, os.O_WRONLY | os.O_APPEND | os.O_CREAT | getattr(os, "O_NOFOLLOW", 0), 0o644
        )
        try:
            _play(folder, record, rig, done, fd, wait, rms_change, peak_change, say)
        finally:
            os.close(fd)
        return done
    finally:
        os.close(lock)


def _drop_torn(log: Path) -> None:
    """Cut a torn last line (the process died writing it) off the record."""
    if not log.exists():
        return
    data = log.read_bytes()
    if data and not data.endswith(b"\n"):
        with open(log, "r+b") as fh:
            fh.truncate(data.rfind(b"\n") + 1)
            fh.flush()
            os.fsync(fh.fileno())


def _play(folder, record, rig, done, fd, wait, rms_change, peak_change, say) -> None:
    drives: dict[str, np.ndarray] = {}
    first: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    for entry in done:  # the monitor's reference is the event's first pass, as played
        first.setdefault(
            entry["event"],
            (np.asarray(entry["rms"]) / entry["level"], np.asarray(entry["peak"]) / entry["level"]),
        )
    limits = getattr(rig, "limits", None)
    for k in range(len(done), len(record["passes"])):
        event, repeat, level, pause = record["passes"][k]
        spec = record["events"][event]
        if event not in drives:
            drives[event] = io.read(folder / spec["drive"]).data
        drive = schedule.pass_drive(drives[event], record["fs"], level, record["join"])
        if limits is not None:
            limits.check(drive, record["fs"])
        _append(fd, {"pass": k, "started": _now(), "event": event, "repeat": repeat})
        response = rig.run(drive)
        rms = np.sqrt(np.mean(response**2, axis=0))
        peak = np.abs(response).max(axis=0)
        flags = []
        if event in first:
            rms0, peak0 = first[event]
            names = record["outputs"]["names"]
            for c, name in enumerate(names):
                for what, now, then, tol in (
                    ("RMS", rms[c] / level, rms0[c], rms_change),
                    ("peak", peak[c] / level, peak0[c], peak_change),
                ):
                    if then > 0 and abs(now / then - 1) > tol:
                        flags.append(f"{name} {what} {now / then - 1:+.0%}")
        else:
            first[event] = (rms / level, peak / level)
        entry = {
            "pass": k,
            "done": _now(),
            "event": event,
            "repeat": repeat,
            "level": level,
            "sha256": spec["sha256"],
            "rms": rms.tolist(),
            "peak": peak.tolist(),
            "flags": flags,
        }
        _append(fd, entry)
        done.append(entry)
        if flags:
            say(f"pass {k} ({event}, repeat {repeat}): against its first pass: {', '.join(flags)}")
        if pause:
            wait(pause)


def report(folder: str | os.PathLike, out: str | os.PathLike | None = None) -> Path:
    """Write the programme's report, ``programme.md``: its events, its schedule, its damage
    against the reference road's, and what has been played (every flagged pass).

    Parameters
    ----------
    folder : path
        A programme folder.
    out : path, optional
        Default ``FOLDER/report``.

    Returns
    -------
    Path
        The report.
    """
    folder = Path(folder)
    record = schedule.opened(folder)
    out = Path(out) if out else folder / "report"
    out.mkdir(parents=True, exist_ok=True)
    inputs = record["inputs"]["names"]
    lines = [f"# Programme: {record['name']}", ""]
    passes = record["passes"]
    hours = record["seconds"] / 3600
    lines += [
        f"{_count(len(record['events']), 'event')}, {_count(len(passes), 'pass')}, "
        f"{hours:.2f} h of drive and "
        f"pauses; each pass tapered in and out over {record['join']:g} s.",
        "",
        "## Events",
        "",
        "| event | session (run) | s | passes | peak drive |",
        "|---|---|---|---|---|",
    ]
    for name, event in record["events"].items():
        count = sum(p[0] == name for p in passes)
        peak = ", ".join(f"{n} {v:.3g}" for n, v in zip(inputs, event["peak"], strict=True))
        lines.append(
            f"| {name} | {event['session']} ({event['run']}) | {event['seconds']:.1f} | "
            f"{count} | {peak} |"
        )
    lines += ["", "## Damage (the targets' pseudo-damage over every pass)", ""]
    lines += schedule.damage_lines(record)
    done = played(folder)
    lines += ["", "## Played", ""]
    lines.append(
        f"{len(done)} of {len(passes)} passes played"
        + (
            f"; cut off and played again: {', '.join(map(str, done.cut_off))}"
            if done.cut_off
            else ""
        )
        + "."
    )
    flagged = [e for e in done if e.get("flags")]
    if flagged:
        lines += [
            "",
            "| pass | event | repeat | flagged against its first pass |",
            "|---|---|---|---|",
        ]
        for e in flagged:
            lines.append(
                f"| {e['pass']} | {e['event']} | {e['repeat']} | {', '.join(e['flags'])} |"
            )
    path = out / "programme.md"
    io.atomic_write(path, ("\n".join(lines) + "\n").encode())
    return path
