"""Durability test programmes: road events, each iterated once as a session, then written as
drive files and a schedule that :mod:`dfid.campaign.play` plays.

A programme file holds a campaign (``[campaign]``, as a sweep's), the events
(``[events.NAME]``: a target file, optionally edited first by :func:`dfid.edit.fatigue_edit`,
and the campaign keys that differ for it) and the sequence (``[[sequence]]``: an event,
its repeats, its level and the pause after each pass):

.. code-block:: toml

    [programme]
    name = "week 1"
    join = 0.5                  # s: each pass is tapered in and out over this
    layout = "events"           # a drive per event; "one": also the schedule as one file
    reference = "road.rsp"      # the measured road the programme stands for (optional)
    reference_repeats = 100     # how many of that road (1)

    [campaign.rig]
    bench = "seven_post"
    [campaign.run]
    iterations = 10

    [events.pave]
    target = "pave.rsp"
    keep_damage = 0.95          # edit it first: cut what does no damage
    edit_join = 0.8             # s of each of the edit's joins (dfid.edit.JOIN)
    drive = "pave.drv"          # iterated for pave.rsp before: cut too, only joins iterated
    [events.pothole]
    target = "pothole.rsp"
    campaign = { "run.iterations" = 15 }

    [[sequence]]
    event = "pave"
    repeats = 500
    [[sequence]]
    event = "pothole"
    repeats = 40
    level = 0.8
    pause = 2.0

``dfid programme FILE --out DIR`` runs each event's campaign as a sweep point (on dask; a
session each in ``DIR/events/``, resumed when run again), exports each event's drive as RPC
III for the controller (``DIR/drives/NAME.drv``, checked against the limits as written) and
as the session recorded it (``NAME.npz``, what ``dfid play`` plays), and writes
``DIR/programme.json`` (every pass of the schedule, each drive's checksum, the rig's
campaign) and ``DIR/sequence.csv``. The pseudo-damage of the
whole programme, per response channel and Basquin exponent, is rainflow over the schedule of
the events' targets as played (each pass scaled and tapered, the pauses at rest), the cycles
between passes and between events included (:func:`dfid.campaign.schedule.schedule_damage`),
against the reference road played its repeats in a row.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .. import io
from ..exceptions import FileFormatError, ParameterError, ShapeError
from .keys import ConfigError, read_toml
from .spec import SCHEMA
from .sweep.grid import _points

__all__ = ["LAYOUTS", "Event", "Programme", "Step", "load"]

#: ``[programme]``'s keys and their defaults (None: none; the name defaults to the file's).
_OPTIONS: dict[str, object] = {
    "name": None,
    "join": 0.5,
    "reference": None,
    "reference_repeats": 1,
    "layout": "events",
}
#: What the programme's drive files are: one per event and the sequence, or also the whole
#: schedule as one long file.
LAYOUTS = ("events", "one")


_EVENT_KEYS = {"target", "keep_damage", "edit_join", "drive", "campaign"}


#: A ``[[sequence]]`` entry's keys and their defaults (the event has none).
_STEP_KEYS: dict[str, object] = {"event": None, "repeats": 1, "level": 1.0, "pause": 0.0}


@dataclass(frozen=True)
class Event:
    """An event of a programme: a target and how its campaign differs.

    Attributes
    ----------
    name : str
    target : Path
        Its target file.
    keep_damage : float or None
        Edit the target first, keeping this share of every channel's damage.
    edit_join : float or None
        s of each of that edit's joins; None: :data:`dfid.edit.JOIN`.
    overrides : dict
        Dotted campaign keys to their values for this event.
    drive : Path or None
        A drive already iterated for the target as given (before any edit). The event's
        campaign starts from it (``[run] drive``); edited, from it cut by the same edit,
        adapting only around the joins (``[run] slices``, each join ±
        :func:`dfid.edit.join_margin` of the model, unless its campaign sets them).
    """

    name: str
    target: Path
    keep_damage: float | None = None
    overrides: dict = field(default_factory=dict)
    drive: Path | None = None
    edit_join: float | None = None


@dataclass(frozen=True)
class Step:
    """An entry of the sequence: ``repeats`` passes of ``event`` at ``level``, each followed
    by ``pause`` seconds.

    Attributes
    ----------
    event : str
    repeats : int
    level : float
        In (0, 1]: the drive's scale.
    pause : float
        s.
    """

    event: str
    repeats: int = 1
    level: float = 1.0
    pause: float = 0.0


@dataclass(frozen=True)
class Programme:
    """A programme file, read and checked (:func:`load`).

    Attributes
    ----------
    source : str
        The file, for messages.
    base : Path
        Where its relative paths start.
    text : str
        The file as written.
    name : str
    join : float
        s of taper at each end of a pass.
    layout : {"events", "one"}
        A drive file per event and the sequence; ``"one"``: also the whole schedule as one
        long file, its pauses at rest.
    reference : Path or None
        The road the programme stands for.
    reference_repeats : int
        How many of that road.
    campaign : dict
        The campaign every event's starts from.
    events : dict of str to Event
    sequence : list of Step
    """

    source: str
    base: Path
    text: str
    name: str
    join: float
    layout: str
    reference: Path | None
    reference_repeats: int
    campaign: dict
    events: dict[str, Event]
    sequence: list[Step]

    def passes(self) -> list[tuple[str, int, float, float]]:
        """Every pass of the schedule in order: ``(event, repeat, level, pause)``."""
        return [
            (step.event, r, step.level, step.pause)
            for step in self.sequence
            for r in range(step.repeats)
        ]


def _bad(source: str, table: str, key: str, message: str) -> ConfigError:
    return ConfigError(source, table, key, message)


def _number(source: str, table: str, key: str, value: object, *, whole: bool = False) -> float:
    ok = isinstance(value, int) if whole else isinstance(value, (int, float))
    if isinstance(value, bool) or not ok or not math.isfinite(float(value)):  # type: ignore[arg-type]
        what = "a whole number" if whole else "a number"
        raise _bad(source, table, key, f"must be {what}, got {value!r}")
    return float(value)  # type: ignore[arg-type]


def load(path: str | os.PathLike) -> Programme:
    """Read and check a programme file (TOML).

    Parameters
    ----------
    path : path

    Returns
    -------
    Programme

    Raises
    ------
    ConfigError
        Not readable TOML, an unknown table or key, a value out of range, a sequence entry
        naming no event, or an event's campaign that breaks the campaign schema.
    """
    path = Path(path)
    source = str(path)
    text, raw = read_toml(
        path,
        ("programme", "campaign", "events", "sequence"),
        "a programme has [programme], [campaign], [events.NAME] and [[sequence]]",
    )
    base = path.resolve().parent
    options = raw.get("programme", {})
    for key in options:
        if key not in _OPTIONS:
            raise _bad(source, "programme", key, f"unknown key; known: {', '.join(_OPTIONS)}")
    join = _number(source, "programme", "join", options.get("join", _OPTIONS["join"]))
    if join < 0:
        raise _bad(source, "programme", "join", f"must be ≥ 0 s, got {join}")
    repeats = int(
        _number(
            source,
            "programme",
            "reference_repeats",
            options.get("reference_repeats", _OPTIONS["reference_repeats"]),
            whole=True,
        )
    )
    if repeats < 1:
        raise _bad(source, "programme", "reference_repeats", f"must be ≥ 1, got {repeats}")
    layout = options.get("layout", _OPTIONS["layout"])
    if layout not in LAYOUTS:
        raise _bad(source, "programme", "layout", f"is one of {', '.join(LAYOUTS)}, got {layout!r}")
    reference = options.get("reference")
    if reference is not None and not isinstance(reference, str):
        raise _bad(source, "programme", "reference", f"must be a file name, got {reference!r}")
    campaign = raw.get("campaign")
    if not isinstance(campaign, dict) or "rig" not in campaign:
        raise _bad(source, "campaign", "", "is missing: a programme needs the rig's campaign")
    for table in campaign:
        if table not in SCHEMA:
            raise _bad(source, f"campaign.{table}", "", "names no campaign table")
    events = _events(source, base, raw.get("events"))
    sequence = _sequence(source, raw.get("sequence"), events)
    # Every event's campaign is checked now, on its target as given, before any is edited.
    _points(
        path, campaign, [{"target.file": str(e.target), **e.overrides} for e in events.values()]
    )
    return Programme(
        source,
        base,
        text,
        str(options.get("name", path.stem)),
        join,
        layout,
        None if reference is None else base / reference,
        repeats,
        campaign,
        events,
        sequence,
    )


def _events(source: str, base: Path, raw: object) -> dict[str, Event]:
    if not isinstance(raw, dict) or not raw:
        raise _bad(source, "events", "", "is missing: a programme needs [events.NAME] tables")
    out = {}
    for name, spec in raw.items():
        table = f"events.{name}"
        if not isinstance(spec, dict):
            raise _bad(source, table, "", "must be a table")
        for key in spec:
            if key not in _EVENT_KEYS:
                raise _bad(
                    source, table, key, f"unknown key; known: {', '.join(sorted(_EVENT_KEYS))}"
                )
        target = spec.get("target")
        if not isinstance(target, str):
            raise _bad(source, table, "target", "must name the event's target file")
        keep = spec.get("keep_damage")
        if keep is not None:
            keep = _number(source, table, "keep_damage", keep)
            if not 0 < keep <= 1:
                raise _bad(source, table, "keep_damage", f"is a share, in (0, 1], got {keep}")
        join = spec.get("edit_join")
        if join is not None:
            join = _number(source, table, "edit_join", join)
            if keep is None or not join > 0:
                raise _bad(source, table, "edit_join", "needs keep_damage, and is > 0 s")
        overrides = spec.get("campaign", {})
        if not isinstance(overrides, dict):
            raise _bad(source, table, "campaign", "must be a table of dotted campaign keys")
        drive = spec.get("drive")
        if drive is not None:
            if not isinstance(drive, str):
                raise _bad(source, table, "drive", f"must name a drive file, got {drive!r}")
            if "run.drive" in overrides:
                raise _bad(source, table, "drive", "and its campaign's run.drive: give one")
            _check_drive(source, table, base / target, base / drive)
        out[name] = Event(
            name,
            base / target,
            keep,
            dict(overrides),
            None if drive is None else base / drive,
            join,
        )
    return out


def _check_drive(source: str, table: str, target: Path, drive: Path) -> None:
    """Refuse an event's drive file unless it is of its target's length and rate."""
    read = {}
    for key, path in (("target", target), ("drive", drive)):
        try:
            read[key] = io.read(path)
        except (FileNotFoundError, FileFormatError, ParameterError, ShapeError) as exc:
            raise _bad(source, table, key, str(exc)) from None
    a, b = read["target"], read["drive"]
    if len(a.data) != len(b.data) or not np.isclose(a.fs, b.fs, rtol=1e-9):
        raise _bad(
            source,
            table,
            "drive",
            f"has {len(b.data)} samples at {b.fs:g} Hz, its target {len(a.data)} at "
            f"{a.fs:g}: it must be the drive iterated for that target",
        )


def _sequence(source: str, raw: object, events: dict[str, Event]) -> list[Step]:
    if not isinstance(raw, list) or not raw or not all(isinstance(s, dict) for s in raw):
        raise _bad(source, "sequence", "", "is missing: a programme needs [[sequence]] entries")
    out = []
    for n, spec in enumerate(raw):
        where = f"sequence {n}"
        for key in spec:
            if key not in _STEP_KEYS:
                raise _bad(
                    source, where, key, f"unknown key; known: {', '.join(sorted(_STEP_KEYS))}"
                )
        event = spec.get("event")
        if event not in events:
            raise _bad(
                source,
                where,
                "event",
                f"{event!r} is not one of the [events] ({', '.join(events)})",
            )
        repeats = int(
            _number(
                source, where, "repeats", spec.get("repeats", _STEP_KEYS["repeats"]), whole=True
            )
        )
        level = _number(source, where, "level", spec.get("level", _STEP_KEYS["level"]))
        pause = _number(source, where, "pause", spec.get("pause", _STEP_KEYS["pause"]))
        if repeats < 1 or not 0 < level <= 1 or pause < 0:
            raise _bad(source, where, "", "repeats must be ≥ 1, level in (0, 1] and pause ≥ 0 s")
        out.append(Step(event, repeats, level, pause))
    return out
