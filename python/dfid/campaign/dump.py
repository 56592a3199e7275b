"""A campaign as TOML text: what :func:`dfid.campaign.spec.load` reads back equal (a sweep's
points and the demo write their campaigns with it)."""

from __future__ import annotations

import json
import math
import re

__all__ = ["dumps", "literal"]


def _key(k: str) -> str:
    return k if re.fullmatch(r"[A-Za-z0-9_-]+", k) else json.dumps(k)


def literal(v: object) -> str:
    """``v`` as a TOML value (``true``, ``1e-08``, ``"lstsq"``, ``[1.0, 2.0]``).

    Parameters
    ----------
    v : bool, int, float, str, list or dict
    """
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        return ("inf" if v > 0 else "-inf") if math.isinf(v) else repr(v)
    if isinstance(v, int):
        return str(v)
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)  # a JSON string is a TOML basic string
    if isinstance(v, list):
        return "[" + ", ".join(literal(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{_key(k)} = {literal(x)}" for k, x in v.items()) + "}"
    raise TypeError(f"{type(v).__name__} has no TOML form")


def dumps(raw: dict) -> str:
    """A campaign (tables of keys; a table value such as ``[target.prepare]`` or
    ``[rig.options]`` as a sub-table) as the TOML that :func:`load` reads back equal.

    Parameters
    ----------
    raw : dict
    """
    lines: list[str] = []
    for table, keys in raw.items():
        lines += ["", f"[{_key(table)}]"]
        nested = {k: v for k, v in keys.items() if isinstance(v, dict)}
        lines += [f"{_key(k)} = {literal(v)}" for k, v in keys.items() if k not in nested]
        for k, sub in nested.items():
            lines += ["", f"[{_key(table)}.{_key(k)}]"]
            lines += [f"{_key(name)} = {literal(v)}" for name, v in sub.items()]
    return "\n".join(lines).lstrip() + "\n"
