"""A programme built: its events iterated as sweep points, their drives written (exact, and
as RPC III within the limits), the schedule and its damage table in ``programme.json``, and
that folder opened again, checked."""

from __future__ import annotations

import csv
import hashlib
import io as _io
import json
import os
from collections.abc import Callable
from pathlib import Path

import numpy as np

from .. import edit as editing
from .. import io
from .._arrays import check_memory
from ..exceptions import DriveLimitError, ParameterError, SessionError
from ..limits import DriveLimits
from ..metrics import damage_in_time, repeated_damage
from ..rig import Rig
from . import build as builders
from . import sweep as sweeps
from .drive_file import write_rpc3_within
from .programme import Event, Programme
from .spec import Campaign, parse
from .sweep.grid import _points

__all__ = ["EXPONENTS", "build", "damage_lines", "opened", "pass_drive", "schedule_damage"]

#: The Basquin exponents of the programme's damage table.
EXPONENTS = editing.EXPONENTS


_FORMAT = "dfid programme"


_VERSION = 1


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _targets(programme: Programme, out: Path, say: Callable[[str], None]) -> dict[str, dict]:
    """Each event's campaign keys beyond its own: its target file, as given or edited into
    ``out/targets/``, and the drive its run 0 plays (its ``drive``, cut by the same edit, and
    then only the joins adapted)."""
    keys: dict[str, dict[str, object]] = {}
    for name, event in programme.events.items():
        keys[name] = {"target.file": str(event.target.resolve())}
        if event.keep_damage is None:
            if event.drive is not None:
                keys[name]["run.drive"] = str(event.drive.resolve())
            continue
        history = io.read(event.target)
        drive = None if event.drive is None else io.read(event.drive)  # checked by load()
        c, rig = _campaign(programme, event)
        try:
            e = editing.fatigue_edit(
                history.data,
                history.fs,
                keep_damage=event.keep_damage,
                join=editing.JOIN if event.edit_join is None else event.edit_join,
                drive=None if drive is None else drive.data,
                limits=None if drive is None else builders.limits(c, rig),
            )
        except ParameterError as exc:
            raise ParameterError(f"[events.{name}]: {exc}") from None
        edited = out / "targets" / f"{name}.npz"
        edited.parent.mkdir(parents=True, exist_ok=True)
        data = e.apply(history.data)
        io.write(edited, io.TimeHistory(data, history.fs, history.names, history.units))
        e.write(edited.with_name(f"{name}.edit.json"))
        keys[name]["target.file"] = str(edited)
        said = f"event {name}: {event.target.name} edited, {e.shortened:.0%} cut"
        if drive is not None:
            cut = edited.with_name(f"{name}.drive.npz")
            io.write(cut, io.TimeHistory(e.apply(drive.data), drive.fs, drive.names, drive.units))
            keys[name]["run.drive"] = str(cut)
            if not e.joins:
                said += "; nothing to join: its drive iterated whole"
            elif "run.slices" not in event.overrides:
                margin = editing.join_margin(builders.model_taps(c, rig), rig.fs)
                keys[name]["run.slices"] = [list(pair) for pair in e.slices(margin)]
                said += f"; its drive cut, the joins ± {margin:g} s to iterate"
        say(said)
    return keys


def _campaign(programme: Programme, event: Event) -> tuple[Campaign, Rig]:
    """``event``'s campaign, parsed, and its rig (for the limits and the model's length)."""
    (point,) = _points(
        Path(programme.source),
        programme.campaign,
        [{"target.file": str(event.target), **event.overrides}],
    )
    c = parse(point.campaign, programme.source, programme.base)
    return c, builders.rig(c)


def _sweep(programme: Programme, keys: dict[str, dict]) -> sweeps.Sweep:
    """The events' campaigns as a sweep, a point each."""
    combos = [{**keys[name], **event.overrides} for name, event in programme.events.items()]
    points = _points(Path(programme.source), programme.campaign, combos)
    return sweeps.Sweep(
        programme.source,
        programme.base,
        programme.text,
        programme.name,
        programme.campaign.get("run", {}).get("tol_db"),
        ["target.file"],
        points,
    )


def _taper(n: int, fs: float, seconds: float) -> np.ndarray:
    """1 in the middle, raised-cosine ramps of ``seconds`` (at most a quarter of ``n``) at
    both ends: each pass starts and ends at rest."""
    ramp = min(int(round(seconds * fs)), n // 4)
    w = np.ones(n)
    if ramp > 1:
        up = 0.5 - 0.5 * np.cos(np.pi * np.arange(ramp) / (ramp - 1))
        w[:ramp], w[n - ramp :] = up, up[::-1]
    return w


def pass_drive(drive: np.ndarray, fs: float, level: float, join: float) -> np.ndarray:
    """What one pass plays: ``level`` times the event's drive, tapered in and out over
    ``join`` seconds.

    Parameters
    ----------
    drive : ndarray, shape (samples, n_inputs)
    fs : float
        Hz.
    level : float
    join : float
        s.
    """
    return drive * (level * _taper(drive.shape[0], fs, join))[:, None]


def schedule_damage(
    passes: list[tuple[str, int, float, float]],
    targets: dict[str, np.ndarray],
    fs: float,
    join: float,
) -> np.ndarray:
    """The pseudo-damage of the whole schedule as played (each pass of its event's target
    scaled and tapered, each pause at rest), per channel and exponent of :data:`EXPONENTS`:
    rainflow over all of it, without laying all of it out. Of each row of passes alike
    (event, level and pause), the first two are laid out with the rest of the schedule; each
    further one closes the same cycles as the one before it and adds its pass's
    :func:`dfid.metrics.repeated_damage` (exact to rounding: the rows' cycles with each
    other, between events, are counted as played).

    Parameters
    ----------
    passes : list of (event, repeat, level, pause)
        :meth:`Programme.passes`.
    targets : dict of ndarray, shape (samples, channels)
        Each event's target.
    fs : float
        Hz.
    join : float
        The passes' taper, s.

    Returns
    -------
    ndarray, shape (channels, exponents)
    """
    rows: list[list] = []
    for event, _, level, pause in passes:
        if rows and rows[-1][0] == (event, level, pause):
            rows[-1][1] += 1
        else:
            rows.append([(event, level, pause), 1])
    pieces, further = [], 0.0
    for (event, level, pause), count in rows:
        played = pass_drive(targets[event], fs, level, join)
        rest = np.zeros((int(round(pause * fs)), played.shape[1]))
        pieces += [played, rest] * min(count, 2)
        if count > 2:
            further = further + (count - 2) * repeated_damage(played, EXPONENTS)
    laid = np.concatenate(pieces)
    return damage_in_time(laid, laid.shape[0], EXPONENTS)[0] + further


def build(
    programme: Programme,
    out: str | os.PathLike,
    *,
    scheduler: str | None = None,
    workers: int | None = None,
    progress: bool | None = None,
    verbose: bool = False,
    say: Callable[[str], None] | None = None,
) -> dict:
    """Iterate every event, then write the programme's drives, schedule and damage table.

    Parameters
    ----------
    programme : Programme
    out : path
        The programme's folder.
    scheduler : str, optional
        A dask scheduler's address (default: a local cluster).
    workers : int, optional
        Local worker processes.
    progress : bool, optional
        A progress bar over the events.
    verbose : bool
        Without a bar, a line per event.
    say : callable, optional
        ``say(text)`` for what is happening.

    Returns
    -------
    dict
        What ``programme.json`` holds.

    Raises
    ------
    SessionError
        An event's campaign did not end with a drive to play (its session says why).
    """
    out = Path(out).resolve()
    say = say or (lambda text: None)
    out.mkdir(parents=True, exist_ok=True)
    keys = _targets(programme, out, say)
    sweep = _sweep(programme, keys)
    rows = sweeps.run(
        sweep,
        out / "events",
        scheduler=scheduler,
        workers=workers,
        progress=progress,
        verbose=verbose,
        say=say,
    )
    name_of = {p.id: name for name, p in zip(programme.events, sweep.points, strict=True)}
    failed = [r for r in rows if r["status"] != "finished"]
    if failed:
        which = ", ".join(name_of[r["point"]] for r in failed)
        raise SessionError(
            f"events {which} did not end ({', '.join(sorted({r['status'] for r in failed}))}): "
            f"see {out / 'events'}; run the same command again to go on"
        )
    return _write(programme, out, sweep, keys)


def _write(programme: Programme, out: Path, sweep: sweeps.Sweep, keys: dict[str, dict]) -> dict:
    from .session import Session

    events, inputs, outputs, fs = {}, None, None, None
    targets: dict[str, np.ndarray] = {}
    every_limit: list[DriveLimits] = []  # every event's: the one-file schedule keeps them all
    for name, point in zip(programme.events, sweep.points, strict=True):
        session = Session.open(out / "events" / point.id)
        run = session.exportable_run()
        drive = session.drive(run)
        levels = {step.level for step in programme.sequence if step.event == name}
        kept = session.limits()
        every_limit += kept
        for limits in kept:
            limits.check(drive.data, drive.fs)
            for level in sorted(levels):  # each pass as played: scaled and tapered
                broken = limits.violations(
                    pass_drive(drive.data, drive.fs, level, programme.join), drive.fs
                )
                if broken:
                    raise DriveLimitError(
                        f"event {name}'s passes at level {level:g}, tapered over "
                        f"{programme.join:g} s, break the limits ({broken[0]}): give "
                        "[programme] join a longer taper"
                    )
        target = session.target()
        fs = drive.fs
        inputs, outputs = session.manifest["inputs"], session.manifest["outputs"]
        path = out / "drives" / f"{name}.drv"
        path.parent.mkdir(exist_ok=True)
        exact = path.with_suffix(".npz")  # what play plays: the session's drive, bit for bit
        io.write(exact, drive)
        write_rpc3_within(path, drive, session.limits())
        targets[name] = target.data
        damage = repeated_damage(pass_drive(target.data, fs, 1.0, programme.join), EXPONENTS)
        events[name] = {
            "session": f"events/{point.id}",
            "run": run,
            "drive": f"drives/{name}.npz",
            "sha256": _sha256(exact),
            "rpc3": f"drives/{name}.drv",
            "rpc3_sha256": _sha256(path),
            "samples": int(drive.data.shape[0]),
            "seconds": drive.data.shape[0] / drive.fs,
            "peak": np.abs(drive.data).max(axis=0).tolist(),
            "target": keys[name]["target.file"],
            "damage": damage.tolist(),
        }
    passes = programme.passes()
    assert fs is not None  # a programme has an event, whose drive gave it
    total = schedule_damage(passes, targets, fs, programme.join)
    reference = None
    if programme.reference is not None:
        road = io.read(programme.reference).data
        once = damage_in_time(road, road.shape[0], EXPONENTS)[0]
        reference = once + (programme.reference_repeats - 1) * repeated_damage(road, EXPONENTS)
    record = {
        "format": _FORMAT,
        "version": _VERSION,
        "name": programme.name,
        "fs": fs,
        "join": programme.join,
        "inputs": inputs,
        "outputs": outputs,
        "campaign": programme.campaign,
        "config_dir": str(programme.base),
        "exponents": list(EXPONENTS),
        "events": events,
        "passes": [list(p) for p in passes],
        "seconds": sum(events[e]["seconds"] + pause for e, _, _, pause in passes),
        "peak": np.max(
            [np.asarray(events[e]["peak"]) * lv for e, _, lv, _ in passes], axis=0
        ).tolist(),
        "damage": total.tolist(),
        "reference_damage": None if reference is None else reference.tolist(),
    }
    io.atomic_write(out / "programme.json", json.dumps(record, indent=1).encode())
    table = _io.StringIO()
    writer = csv.writer(table)
    writer.writerow(["pass", "event", "repeat", "level", "pause_s", "drive"])
    for k, (event, r, level, pause) in enumerate(passes):
        writer.writerow([k, event, r, level, pause, events[event]["rpc3"]])
    io.atomic_write(out / "sequence.csv", table.getvalue().encode())
    if programme.layout == "one":
        _write_one(out, record, every_limit)
    return record


def _write_one(out: Path, record: dict, limits: list[DriveLimits]) -> None:
    """The whole schedule as one RPC III drive, ``drives/programme.drv``: every pass as
    played, each pause at rest."""
    fs = record["fs"]
    samples = sum(
        record["events"][e]["samples"] + round(pause * fs) for e, _, _, pause in record["passes"]
    )
    check_memory(8.0 * samples * len(record["inputs"]["names"]) * 2, "the one-file schedule")
    drives = {name: io.read(out / e["drive"]).data for name, e in record["events"].items()}
    parts = []
    for event, _, level, pause in record["passes"]:
        parts.append(pass_drive(drives[event], fs, level, record["join"]))
        parts.append(np.zeros((round(pause * fs), drives[event].shape[1])))
    whole = io.TimeHistory(
        np.concatenate(parts), fs, record["inputs"]["names"], record["inputs"]["units"]
    )
    write_rpc3_within(out / "drives" / "programme.drv", whole, limits)


def opened(out: str | os.PathLike) -> dict:
    """A programme folder's ``programme.json``, checked: its drives match their checksums.

    Parameters
    ----------
    out : path

    Raises
    ------
    SessionError
        Not a programme folder, or a drive file is missing or changed.
    """
    out = Path(out)
    try:
        record = json.loads((out / "programme.json").read_text())
    except FileNotFoundError:
        raise SessionError(
            f"{out} holds no programme (no programme.json): "
            "make one with dfid programme FILE --out DIR"
        ) from None
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise SessionError(f"{out}/programme.json is damaged: {exc}") from None
    if not isinstance(record, dict) or record.get("format") != _FORMAT:
        raise SessionError(f"{out}/programme.json is not a dfid programme's")
    root = out.resolve()
    for name, event in record["events"].items():
        for key, digest in (("drive", "sha256"), ("rpc3", "rpc3_sha256")):
            path = (out / str(event[key])).resolve()
            if path.parent != root / "drives":
                raise SessionError(f"{out}: event {name}'s {key} {event[key]!r} is outside drives/")
            if not path.is_file() or _sha256(path) != event[digest]:
                raise SessionError(f"{path} is missing or does not match its checksum")
    return record


def damage_lines(record: dict) -> list[str]:
    """The programme's damage table in markdown: per response channel and exponent, the
    programme's pseudo-damage and, with a reference road, its ratio to the road's.

    Parameters
    ----------
    record : dict
        ``programme.json``.
    """
    ms = record["exponents"]
    names = record["outputs"]["names"]
    damage = np.asarray(record["damage"])
    reference = record.get("reference_damage")
    head = " | ".join(f"m = {m:g}" for m in ms)
    lines = [f"| channel | {head} |", "|---|" + "---|" * len(ms)]
    for c, name in enumerate(names):
        if reference is None:
            cells = " | ".join(f"{d:.3g}" for d in damage[c])
        else:
            ref = np.asarray(reference)[c]
            cells = " | ".join(
                f"{d:.3g} ({d / r:.2f} of the road)" if r > 0 else f"{d:.3g}"
                for d, r in zip(damage[c], ref, strict=True)
            )
        lines.append(f"| {name} | {cells} |")
    return lines
