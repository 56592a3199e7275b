"""A sweep file read into its points: the campaign, the grid's product and the cases, each point
checked against the schema and named by a hash of its whole campaign."""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path

from ...exceptions import DfidError
from ..keys import read_toml
from ..spec import SCHEMA, ConfigError, default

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
        :mod:`dfid.campaign.spec` (the message names the point).
    """
    path = Path(path)
    source = str(path)
    text, raw = _read(path)
    options = _options(source, raw)
    campaign = raw.get("campaign")
    if not isinstance(campaign, dict) or not campaign:
        raise ConfigError(
            source, "campaign", "", "is missing: a sweep needs the campaign it varies"
        )
    combos = _combinations(source, raw, options["combine"])
    keys: list[str] = []
    for combo in combos:
        keys += [k for k in combo if k not in keys]
    tol = options["tol_db"]
    return Sweep(
        source,
        path.resolve().parent,
        text,
        str(options.get("name", path.stem)),
        None if tol is None else float(tol),
        keys,
        _points(path, campaign, combos),
    )


def _read(path: Path) -> tuple[str, dict]:
    """The sweep file's text and its TOML, with its tables known."""
    return read_toml(
        path,
        ("sweep", "campaign", "grid", "cases"),
        "a sweep has [sweep], [campaign], [grid], [[cases]]",
    )


def _options(source: str, raw: dict) -> dict:
    """``[sweep]``, checked, with ``combine`` and ``tol_db`` (the campaign's, unless set)."""
    options = dict(raw.get("sweep", {}))
    for key in options:
        if key not in _SWEEP_KEYS:
            raise ConfigError(
                source, "sweep", key, f"unknown key; known: {', '.join(sorted(_SWEEP_KEYS))}"
            )
    combine = options.setdefault("combine", "append")
    if combine not in ("append", "product"):
        raise ConfigError(
            source, "sweep", "combine", f'must be "append" or "product", got {combine!r}'
        )
    tol = options.get("tol_db", raw.get("campaign", {}).get("run", {}).get("tol_db"))
    if tol is not None and (
        not isinstance(tol, (int, float)) or isinstance(tol, bool) or not math.isfinite(tol)
    ):
        raise ConfigError(source, "sweep", "tol_db", f"must be a number (dB), got {tol!r}")
    options["tol_db"] = tol
    return options


def _combinations(source: str, raw: dict, combine: str) -> list[dict]:
    """Every point's overrides: the grid's product, and the cases after it or times it."""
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
        return [{**case, **p} for case in cases for p in product or [{}]]
    return product + cases


def _points(path: Path, campaign: dict, combos: list[dict]) -> list[Point]:
    """A point per combination, each campaign checked and named by its hash; no two alike."""
    from ..spec import parse

    source = str(path)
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
        parse(point_campaign, where, path.resolve().parent)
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
    return points


def _cell(v: object) -> str:
    if v is None:
        return ""
    if isinstance(v, (list, dict)):
        return json.dumps(v)
    if isinstance(v, float):
        return repr(v)
    return str(v)
