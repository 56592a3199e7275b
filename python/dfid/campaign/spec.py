"""The campaign file as typed values: a frozen dataclass per table, and per kind of the
tables that have kinds (:mod:`dfid.campaign.inputs`: the rig, the target, the model;
:mod:`dfid.campaign.controls`: the method, the limits, the gate, the run, the stop). Each
field declares its key once (type, range, default and doc); the schema (:data:`SCHEMA`),
``docs/config.md``, the sweep's grid keys, resume's amendable tables and every default the
builders read come from those declarations.

:func:`parse` checks a TOML document against them, table by table and then the rules
between keys, before anything is built, so that a typo or a value out of range is one line
naming the file, the table and the key; it returns a :class:`Campaign`.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .. import methods
from ..benches import BENCHES
from ..exceptions import ParameterError, ShapeError
from ..limits import ResponseLimits
from .controls import Gate, Limits, Method, ResponseBounds, Run, Stop
from .inputs import (
    DEFAULT_TAPS,
    AcousticRig,
    AcousticTarget,
    BenchRig,
    FactoryRig,
    FileModel,
    FileTarget,
    IdentifiedModel,
    LapTarget,
    Prepare,
    ServiceTarget,
)
from .keys import ConfigError, Key, Table, check_keys, keys_of, read_toml, unknown

__all__ = [
    "AMENDABLE",
    "DEFAULT_TAPS",
    "PREPARE",
    "SCHEMA",
    "AcousticRig",
    "AcousticTarget",
    "BenchRig",
    "Campaign",
    "ConfigError",
    "FactoryRig",
    "FileModel",
    "FileTarget",
    "Gate",
    "IdentifiedModel",
    "Key",
    "LapTarget",
    "Limits",
    "Method",
    "Prepare",
    "ResponseBounds",
    "Run",
    "ServiceTarget",
    "Stop",
    "RENAMED",
    "default",
    "load",
    "migrate",
    "parse",
]

#: Each table's kinds, in the order the docs list them; a table of one kind is that kind.
KINDS: dict[str, tuple[type[Table], ...]] = {
    "rig": (BenchRig, AcousticRig, FactoryRig),
    "target": (ServiceTarget, LapTarget, AcousticTarget, FileTarget),
    "model": (IdentifiedModel, FileModel),
    "method": (Method,),
    "limits": (Limits,),
    "response_limits": (ResponseBounds,),
    "gate": (Gate,),
    "run": (Run,),
    "stop": (Stop,),
}


def _union(kinds: tuple[type[Table], ...]) -> dict[str, Key]:
    out: dict[str, Key] = {}
    for kind in kinds:
        for name, spec in keys_of(kind).items():
            out.setdefault(name, spec)
    return out


#: Every table's keys (of all its kinds), as :func:`parse` checks them first.
SCHEMA: dict[str, dict[str, Key]] = {table: _union(kinds) for table, kinds in KINDS.items()}
#: ``[target.prepare]``'s keys.
PREPARE: dict[str, Key] = keys_of(Prepare)
#: The tables ``dfid resume --config`` may change: the budget, the stop criteria, the limits.
#: (A raised abort level is how a campaign goes on after an abort.)
AMENDABLE: tuple[str, ...] = tuple(t for t, (kind, *_) in KINDS.items() if kind.AMENDABLE)


#: Method options an earlier dfid named otherwise: (method, old key) to the key now, how
#: the value becomes the new one's, and those words for a campaign file that still uses it.
RENAMED: dict[tuple[str, str], tuple[str, Callable[[Any], Any], str]] = {
    ("newton", "regularization"): ("ridge", lambda v: v, "the same value"),
    ("freq_ilc", "regularization"): ("rule", lambda v: v, "the same value"),
    ("freq_ilc", "lam"): (
        "ridge",
        lambda v: v * v,
        "its square: λ relative to λmax(ĜᴴĜ), as newton's ridge",
    ),
}


def migrate(raw: dict) -> dict:
    """A recorded campaign with its method options under today's names (:data:`RENAMED`),
    so that a session an earlier dfid wrote opens and resumes, replaying bit for bit.

    Parameters
    ----------
    raw : dict
        The campaign as the session recorded it; not changed.
    """
    method = raw.get("method")
    if not isinstance(method, dict):
        return raw
    name = method.get("name", default("method", "name"))
    renamed = {}
    for k, v in method.items():
        new, how, _ = RENAMED.get((name, k), (k, None, ""))
        number = isinstance(v, (int, float)) and not isinstance(v, bool)
        renamed[new] = how(v) if how is not None and number else v  # else parse refuses it
    return {**raw, "method": renamed}


def default(table: str, name: str) -> object:
    """The value an absent ``[table] name`` takes, as its field declares it, once: what
    the builders read (``table`` may be ``"target.prepare"``).

    Parameters
    ----------
    table, name : str

    Raises
    ------
    KeyError
        No such key, or its default is words ("none", "the bench's"), not a value.
    """
    spec = (PREPARE if table == "target.prepare" else SCHEMA[table])[name]
    if not spec.has_value:
        raise KeyError(f"[{table}] {name} has no default value (its default: {spec.default!r})")
    return spec.default


@dataclass(frozen=True)
class Campaign:
    """A campaign file, checked and typed: what :func:`parse` returns.

    Attributes
    ----------
    rig : BenchRig, AcousticRig or FactoryRig
    target : ServiceTarget, LapTarget, AcousticTarget or FileTarget
    model : IdentifiedModel or FileModel
    method : Method
    limits : Limits
    response_limits : ResponseBounds
    gate : Gate
    run : Run
    stop : Stop
    raw : dict
        The document as written: what a session records and resume compares.
    source : str
        The file it came from, for messages.
    base : Path
        The folder its relative paths start from.
    """

    rig: BenchRig | AcousticRig | FactoryRig
    target: ServiceTarget | LapTarget | AcousticTarget | FileTarget
    model: IdentifiedModel | FileModel
    method: Method
    limits: Limits
    response_limits: ResponseBounds
    gate: Gate
    run: Run
    stop: Stop
    raw: dict = field(compare=False)
    source: str = "<config>"
    base: Path = Path(".")

    def path(self, value: str) -> Path:
        """``value`` relative to the campaign file's folder.

        Parameters
        ----------
        value : str
        """
        p = Path(value)
        return p if p.is_absolute() else self.base / p

    def error(self, table: str, name: str, message: str) -> ConfigError:
        """This file's error on ``[table] name``.

        Parameters
        ----------
        table, name, message : str
        """
        return ConfigError(self.source, table, name, message)


def parse(raw: dict, source: str | Path = "<config>", base: str | Path = ".") -> Campaign:
    """Check a parsed campaign file against its tables and their rules, and type it.

    Parameters
    ----------
    raw : dict
        The TOML document.
    source : str or Path
        The file it came from, for the messages.
    base : str or Path
        The folder relative paths start from.

    Returns
    -------
    Campaign

    Raises
    ------
    ConfigError
        The first problem found, naming the table and the key.
    """
    source = str(source)
    for table, value in raw.items():
        if table not in KINDS:
            raise unknown(source, "", table, KINDS)
        if not isinstance(value, dict):
            raise ConfigError(source, table, "", "must be a table")
    t = {name: raw.get(name, {}) for name in KINDS}
    for table in KINDS:
        if table != "method":
            check_keys(source, table, t[table], SCHEMA[table])
    if "prepare" in t["target"]:
        check_keys(source, "target.prepare", t["target"]["prepare"], PREPARE)
    _check_method(source, t["method"])
    kinds = {table: _kind(source, table, t[table]) for table in KINDS}
    _check_rig(source, t["rig"], kinds["rig"])
    _check_target(source, t["target"], t["rig"], kinds)
    _check_model(source, t["model"], kinds)
    _check_limits(source, t["limits"])
    if t["stop"] and not set(t["stop"]) - Stop.MEASURES:
        raise ConfigError(
            source,
            "stop",
            next(iter(t["stop"])),
            "sets how a bound is measured, but [stop] "
            "gives no bound (nee_db, trac, pseudo_damage...)",
        )
    if t["response_limits"]:
        try:
            ResponseLimits(**t["response_limits"])
        except (ParameterError, ShapeError) as exc:
            raise ConfigError(source, "response_limits", "", str(exc)) from None
    method = dict(t["method"])
    name = method.pop("name", default("method", "name"))
    typed: dict[str, Any] = {
        table: _typed(kinds[table], t[table]) for table in KINDS if table != "method"
    }
    return Campaign(method=Method(name, method), raw=raw, source=source, base=Path(base), **typed)


def load(path: str | Path) -> Campaign:
    """Read and check a campaign file (TOML).

    Parameters
    ----------
    path : path

    Returns
    -------
    Campaign

    Raises
    ------
    ConfigError
        Not a readable TOML file, or it breaks the schema.
    """
    path = Path(path)
    _, raw = read_toml(path)
    return parse(raw, path, path.resolve().parent)


def _kind(source: str, table: str, values: dict) -> type[Table]:
    """The kind of ``[table]`` its keys name; a key its kind does not have is refused."""
    kinds = KINDS[table]
    named = [k for k in kinds if k.KIND is not None]
    if len(kinds) == 1:
        return kinds[0]
    fallback = [k for k in kinds if k.KIND is None]
    given = [k for k in named if k.KIND in values]
    if fallback and not given:
        kind = fallback[0]
    elif len(given) == 1:
        kind = given[0]
    else:
        names = tuple(str(k.KIND) for k in named)
        said = f"got {', '.join(str(k.KIND) for k in given)}" if given else "got none"
        raise ConfigError(source, table, "", f"needs exactly one of {', '.join(names)} ({said})")
    own = keys_of(kind)
    for name in values:
        if name not in own:
            where = " or ".join(k.NAMED for k in kinds if name in keys_of(k))
            raise ConfigError(source, table, name, f"applies only to {where}")
    return kind


def _typed(kind: type, values: dict) -> object:
    """``values`` as an instance of ``kind``: lists made tuples, a nested table its own."""
    out = {}
    for f in dataclasses.fields(kind):
        if f.name not in values:
            continue
        v = values[f.name]
        nested = f.metadata.get("table")
        out[f.name] = _typed(nested, v) if nested else _frozen(v)
    return kind(**out)


def _frozen(v: object) -> object:
    return tuple(_frozen(x) for x in v) if isinstance(v, list) else v


def _check_method(source: str, spec: dict) -> None:
    name = spec.get("name", default("method", "name"))
    check_keys(source, "method", {"name": name}, SCHEMA["method"])
    known = methods.options(name)
    for name_, v in spec.items():
        if name_ == "name":
            continue
        if (name, name_) in RENAMED:
            new, _, words = RENAMED[(name, name_)]
            raise ConfigError(source, "method", name_, f"is now {new} ({words})")
        if name_ not in known:
            raise unknown(source, "method", name_, ["name", *known])
        kinds = known[name_].types
        given = _kind_of(v)
        if given not in kinds:
            raise ConfigError(
                source, "method", name_, f"{name} takes {' or '.join(kinds)} here, got {v!r}"
            )
    # Ranges: the method's own constructor checks them, on a stand-in model (list-valued
    # options are per channel and are checked against the real model later).
    from ..models import FirModel

    scalars = {k: v for k, v in spec.items() if k != "name" and not isinstance(v, list)}
    scalars.pop("taps", None), scalars.pop("delay", None)
    try:
        methods.build(name, FirModel(np.array([[[1.0, 0.5]]]), 1.0), **scalars)
    except ParameterError as exc:
        text = str(exc)
        bad = next((k for k in scalars if text.startswith(k)), "")
        raise ConfigError(source, "method", bad, text) from None


def _kind_of(v) -> str:
    for kind, name in ((bool, "bool"), (int, "int"), (float, "float"), (str, "str")):
        if isinstance(v, kind):
            return name
    return "list" if isinstance(v, list) else type(v).__name__


def _check_rig(source: str, rig: dict, kind: type[Table]) -> None:
    if kind is BenchRig and rig["bench"] == "random_mimo" and "options" not in rig:
        raise ConfigError(
            source, "rig", "options", "random_mimo needs n_outputs, n_inputs and order"
        )


def _check_target(source: str, target: dict, rig: dict, kinds: dict[str, type[Table]]) -> None:
    """``[target]``'s rules against the rig's kind."""
    which = kinds["target"].KIND
    if which in ("service", "lap"):
        if target[which] is not True:
            raise ConfigError(source, "target", which, "must be true when given")
        if kinds["rig"] is not BenchRig:
            raise ConfigError(source, "target", which, "needs a bench rig")
    if which == "service" and not BENCHES[rig["bench"]].service:
        raise ConfigError(
            source,
            "target",
            "service",
            f"the {rig['bench']} bench has no service target: use lap = true (a random lap)",
        )
    if which == "acoustic" and kinds["rig"] is not AcousticRig:
        raise ConfigError(source, "target", "acoustic", "needs an acoustic rig")


def _check_model(source: str, model: dict, kinds: dict[str, type[Table]]) -> None:
    """``[model]``'s rules against the rig's kind."""
    if kinds["model"] is FileModel:
        return
    rig = kinds["rig"]
    if rig is FactoryRig and "drive" not in model:
        raise ConfigError(source, "model", "", "a factory rig needs file or drive")
    if rig is AcousticRig:
        for name in ("compare", "noise_floor"):
            if name in model:
                raise ConfigError(source, "model", name, "applies to a bench or a [model] drive")
        if "drive" in model:
            raise ConfigError(source, "model", "drive", "the acoustic room is identified by chirps")
    identify = model.get("identify", default("model", "identify"))
    used = {identify, *model.get("compare", [])}
    if identify in model.get("compare", []):
        raise ConfigError(source, "model", "compare", "names the identify method itself")
    for name, how in (("passes", "lms"), ("safety", "lms"), ("ridge", "lstsq")):
        if name in model and how not in used:
            raise ConfigError(source, "model", name, f"applies when {how!r} identifies")
    for name in ("seconds", "seed"):
        if name in model and "drive" in model:
            raise ConfigError(
                source, "model", name, "applies to the rig's own drive, not to [model] drive"
            )


def _check_limits(source: str, spec: dict) -> None:
    lo, hi = spec.get("min"), spec.get("max")

    def values(v):
        return v if isinstance(v, list) else [v]

    if lo is not None and hi is not None:
        a, b = values(lo), values(hi)
        if len(a) != len(b) and 1 not in (len(a), len(b)):
            raise ConfigError(source, "limits", "max", f"has {len(b)} values, min has {len(a)}")
        n = max(len(a), len(b))
        for i, (x, y) in enumerate(zip(a * (n // len(a)), b * (n // len(b)), strict=True)):
            if x >= y:
                raise ConfigError(
                    source, "limits", "min", f"{x} is not below max {y} (channel {i})"
                )
    # The first run plays the zero drive: limits that exclude it cannot be met.
    if lo is not None and any(x > 0 for x in values(lo)):
        raise ConfigError(source, "limits", "min", "must be ≤ 0: the first run plays zeros")
    if hi is not None and any(x < 0 for x in values(hi)):
        raise ConfigError(source, "limits", "max", "must be ≥ 0: the first run plays zeros")
