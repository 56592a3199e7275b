"""A session's manifest: its format and version, and the checks that refuse a manifest edited by
hand or damaged (key by key, run by run) before anything is read on its word."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ...exceptions import SessionError
from ...limits import DriveLimits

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
    outputs = 0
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
        outputs = len(names)
    for check in (_scalars_problem, _config_problem, _listings_problem):
        if problem := check(m):
            return problem
    for i, r in enumerate(m["runs"]):
        if problem := _run_problem(r, i, outputs):
            return f"run {i}: {problem}"
    return None


def _scalars_problem(m: dict) -> str | None:
    """The manifest's rate, its typed keys and the keys every session has."""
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
    return None


def _config_problem(m: dict) -> str | None:
    """The recorded configuration against the schema: what report, export and resume read,
    as the campaign file gave it (a session made from the API, without a file, has none)."""
    from ..spec import ConfigError, migrate, parse

    try:
        if m["config"]:
            parse(migrate(_from_json(m["config"])), "its configuration")
    except ConfigError as exc:
        return str(exc)
    return None


def _listings_problem(m: dict) -> str | None:
    """The files' digests, the comparisons, the rig's limits and the lists of records."""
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


def _version() -> str:
    from ... import __version__

    return __version__
