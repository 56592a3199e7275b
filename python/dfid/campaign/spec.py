"""The campaign configuration's schema: every table, every key, its type, range and default,
and the rules between keys. :func:`validate` checks a parsed TOML document against it before
anything is built, so a typo or a value out of range is one line naming the file, the table
and the key; ``docs/config.md`` is :func:`markdown` of it.
"""

from __future__ import annotations

import difflib
import math
import numbers
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .. import acoustic, ident, methods
from ..benches import BENCHES
from ..exceptions import ParameterError, ShapeError
from ..gate import DEFAULT_GATE
from ..limits import ResponseLimits

__all__ = [
    "DEFAULT_TAPS",
    "PREPARE",
    "SCHEMA",
    "ConfigError",
    "Key",
    "default",
    "markdown",
    "validate",
]

_LAYOUTS = ("unshifted", "shifted")
#: ``[model] taps`` of a rig that is no bench (a bench's is its own).
DEFAULT_TAPS = 1000
_TARGET_RECORDINGS = ("sine", "speech")


class ConfigError(ParameterError):
    """A campaign configuration breaks its schema.

    Parameters
    ----------
    source : str
        The file (or ``<config>``).
    table, key : str
        Where: ``key`` is empty for a whole table, both for the whole file.
    message : str
        What is wrong.
    """

    def __init__(self, source: str, table: str, key: str, message: str) -> None:
        self.source, self.table, self.key = source, table, key
        where = (f"[{table}]" if table else "") + (f" {key}" if key else "")
        super().__init__(
            f"{source}: {where.strip()}: {message}" if where else f"{source}: {message}"
        )


@dataclass(frozen=True)
class Key:
    """One key of a table.

    Attributes
    ----------
    kind : str
        ``int``, ``float``, ``bool``, ``str``, ``floats`` (a number, or a list of one per
        channel), ``interval`` (two increasing numbers), ``intervals`` (a list of them) or
        ``table`` (free-form keys) or ``snr`` (a number, or ``inf`` for none).
    doc : str
    default : object
        What an absent key means, in words or as a value.
    choices : tuple
        The allowed values of a ``str`` key (``()``: any).
    check : callable, optional
        ``check(value)`` returns what is wrong, or None.
    """

    kind: str
    doc: str
    default: object = None
    choices: tuple = field(default=(), kw_only=True)
    check: Callable[[object], str | None] | None = field(default=None, kw_only=True, compare=False)


def _at_least(low: float) -> Callable[[object], str | None]:
    def check(v):
        return None if _all(v, lambda x: x >= low) else f"must be at least {low:g}, got {v}"

    return check


def _positive(v) -> str | None:
    return None if _all(v, lambda x: x > 0) else f"must be positive, got {v}"


def _ramp_levels(v) -> str | None:
    levels = v if isinstance(v, list) else [v]
    if not all(0 < x <= 1 for x in levels):
        return f"every level must be in (0, 1], got {v}"
    if any(b < a for a, b in zip(levels, levels[1:], strict=False)):
        return f"levels must not decrease, got {v}"
    return None


def _above_zero(v) -> str | None:
    return None if v[0] > 0 else f"must start above 0 Hz, got {v}"


def _fraction(v) -> str | None:
    return None if 0 < v <= 1 else f"must be in (0, 1], got {v}"


def _negative(v) -> str | None:
    return None if v < 0 else f"must be negative (dB below the target), got {v}"


def _all(v, test) -> bool:
    return all(test(x) for x in (v if isinstance(v, list) else [v]))


def _unit(v) -> str | None:
    return None if 0 < v <= 1 else f"must be in (0, 1], got {v}"


def _factory(v) -> str | None:
    module, _, name = str(v).partition(":")
    return None if module and name else f"must read 'module:function', got {v!r}"


def _band(v) -> str | None:
    return None if v[0] >= 0 else f"must start at 0 Hz or above, got {v}"


SCHEMA: dict[str, dict[str, Key]] = {
    "rig": {
        "bench": Key("str", "A bench of `dfid.benches.BENCHES`.", choices=tuple(BENCHES)),
        "acoustic": Key(
            "str",
            "An acoustic-room configuration (speakers × microphones).",
            choices=tuple(acoustic.CONFIGURATIONS),
        ),
        "factory": Key(
            "str",
            "Your own rig: `module:function`, called with `[rig.options]`; a module beside "
            "the TOML file is found there.",
            check=_factory,
        ),
        "options": Key(
            "table", "Keyword arguments of the factory, or of the bench (e.g. `random_mimo`)."
        ),
        "layout": Key("str", "The acoustic room's layout.", "unshifted", choices=_LAYOUTS),
        "snr_db": Key(
            "snr",
            "Measurement noise of a simulated bench (dB SNR; `inf`: none, which a sweep's grid "
            "can mix with finite levels).",
            "none",
        ),
        "seed": Key("int", "Seed of the simulated noise.", 0, check=_at_least(0)),
    },
    "target": {
        "service": Key("bool", "The bench's service target (`dfid.benches.service_target`)."),
        "acoustic": Key(
            "str", "A recording made in the unshifted room.", choices=_TARGET_RECORDINGS
        ),
        "file": Key(
            "str",
            "A target file in any `dfid.io` format (RPC III, WAV, CSV, NPZ). Named columns are "
            "matched to the rig's outputs by name (reordered; other names are refused), "
            "unnamed ones taken in order; a unit other than the output's is refused.",
        ),
        "lap": Key(
            "bool",
            "A random lap target nobody tuned for (`dfid.benches.lap_target`), drawn from `seed`.",
        ),
        "seed": Key("int", "Seed of the service or lap target.", 0, check=_at_least(0)),
        "prepare": Key(
            "table",
            "Prepare a target file (`dfid.prepare.prepare`): the `[target.prepare]` keys below.",
        ),
    },
    "model": {
        "identify": Key(
            "str", "How to identify the model on the rig.", "lstsq", choices=("lstsq", "lms")
        ),
        "file": Key("str", "A model file: NPZ with `taps` (outputs, inputs, taps) and `fs`."),
        "drive": Key(
            "str", "The identification drive, a `dfid.io` file (needed for a factory rig)."
        ),
        "taps": Key(
            "int",
            "FIR length.",
            f"the bench's ({BENCHES['quarter_car'].taps} for the quarter car), else {DEFAULT_TAPS}",
            check=_at_least(1),
        ),
        "noise_floor": Key(
            "float",
            "Measure the rig at rest for this long (s) before identifying, and warn on each "
            "output the identification drive leaves less than 30 dB above that floor.",
            "none",
            check=_positive,
        ),
        "seconds": Key(
            "float",
            "Length of the identification drive (s).",
            "the bench's; the acoustic room's 40 (`dfid.acoustic.identify_paths`)",
            check=_positive,
        ),
        "seed": Key("int", "Seed of a bench's identification drive.", 7, check=_at_least(0)),
        "passes": Key("int", "LMS passes over the identification record.", 20, check=_at_least(1)),
        "safety": Key(
            "float",
            "LMS step as a fraction of its stability bound (normalized LMS), in (0, 1].",
            ident.LMS_SAFETY,
            check=_unit,
        ),
        "compare": Key(
            "strs",
            "Also identify by these methods, for the report's comparison (not used to drive).",
            "none",
            choices=("lstsq", "lms"),
        ),
        "ridge": Key(
            "ridge",
            'Least-squares ridge relative to the drive\'s energy; `"auto"`: the smallest '
            "that keeps the model's gain where the drive had no energy below its gain where "
            "it had (`dfid.ident.select_ridge`): a noise-free rig keeps the least, a noisy one "
            "gets what its noise needs.",
            ident.CAMPAIGN_RIDGE,
            check=lambda v: None if v == "auto" else _at_least(0)(v),
        ),
    },
    "method": {
        "name": Key(
            "str",
            "The method; its options are the table's other keys.",
            "newton",
            choices=tuple(methods.METHODS),
        ),
    },
    "limits": {
        "min": Key(
            "floats",
            "Lowest drive, in the drive's unit (per channel or for all). The rig's own "
            "limits hold as well: a drive keeps both, whichever is tighter on a channel.",
            "none",
        ),
        "max": Key("floats", "Highest drive.", "none"),
        "max_rate": Key("floats", "Largest slew rate (unit/s).", "none", check=_positive),
        "max_rms": Key("floats", "Largest RMS over the record.", "none", check=_positive),
        "clip": Key(
            "switch",
            "`updates`: clip the method's proposals over the limits (recorded per run, the "
            "first warns) and refuse an initial drive over them; `true`: clip every drive; "
            "`false`: stop the campaign on any drive over them.",
            "updates",
            choices=("updates",),
        ),
    },
    "response_limits": {
        "warn_peak": Key(
            "floats",
            "Largest |response| before a run is flagged (per channel or for all).",
            "none",
            check=_positive,
        ),
        "abort_peak": Key(
            "floats",
            "Largest |response| before the campaign aborts (the run is rejected; raise it "
            "and `dfid resume` to go on).",
            "none",
            check=_positive,
        ),
        "warn_rms": Key(
            "floats", "Largest response RMS before a run is flagged.", "none", check=_positive
        ),
        "abort_rms": Key(
            "floats", "Largest response RMS before the campaign aborts.", "none", check=_positive
        ),
    },
    "gate": {
        "check": Key(
            "bool",
            "Check every measurement before it is used (identification and every run): "
            "non-finite values, dead or dropped-out channels, a converter at full scale, a "
            "latency that jumped, a gain off from the model's prediction.",
            True,
        ),
        "retries": Key(
            "int",
            "Acquisitions made again after one fails, before the campaign fails (DaqError).",
            DEFAULT_GATE.retries,
            check=_at_least(0),
        ),
        "dropout": Key(
            "float",
            "Shortest flat stretch that counts as a dropout (s).",
            DEFAULT_GATE.dropout,
            check=_positive,
        ),
        "lag": Key(
            "float",
            "Largest change of the latency from the first run's (s).",
            DEFAULT_GATE.lag,
            check=_positive,
        ),
        "gain_db": Key(
            "float",
            "Largest gain of a measurement off the model's prediction (dB).",
            DEFAULT_GATE.gain_db,
            check=_positive,
        ),
        "full_scale": Key(
            "floats",
            "The converter's full scale per output (or for all), in the response's unit.",
            "the rig's `full_scale`",
            check=_positive,
        ),
    },
    "run": {
        "iterations": Key(
            "int", "Rig runs in total, the first (zero drive) included.", 20, check=_at_least(1)
        ),
        "tol_db": Key(
            "float",
            "Stop once every output's NEE is at or below this (dB).",
            "none",
            check=_negative,
        ),
        "slices": Key(
            "intervals", "Adapt only within these time intervals (s).", "the whole record"
        ),
        "relax": Key("bool", "Halve the step and redo a run that made the error grow.", True),
        "ramp": Key(
            "floats",
            "Level ramp: run 1 aims at this fraction of the target, run 2 at the next... "
            "(each in (0, 1], never decreasing), later runs at full level.",
            "none",
            check=_ramp_levels,
        ),
        "relax_tol": Key(
            "float", "Growth of the error energy tolerated (a fraction).", 0.0, check=_at_least(0)
        ),
        "align": Key(
            "bool",
            "Align each measurement to the model's prediction (for a DAQ with unknown latency).",
            "true for the acoustic room",
        ),
    },
    "stop": {
        "nee_db": Key("float", "NEE at or below this on every channel (dB).", check=_negative),
        "spectral_nee_db": Key("float", "Spectral NEE at or below this (dB).", check=_negative),
        "rms_ratio_db": Key(
            "float",
            "RMS level of every channel within ± this of its target's (dB).",
            check=_positive,
        ),
        "trac": Key(
            "float",
            "TRAC (time response assurance criterion) at least this on every channel.",
            check=_fraction,
        ),
        "global_rms_db": Key(
            "float",
            "MIL-STD-810H global RMS error (1 s frames) within ± this (dB).",
            check=_positive,
        ),
        "global_asd_db": Key(
            "float",
            "MIL-STD-810H global ASD error within ± this on every line (dB).",
            check=_positive,
        ),
        "global_srs_db": Key(
            "float",
            "MIL-STD-810H global SRS error (maximax, Q = 10) within ± this (dB).",
            check=_positive,
        ),
        "asd_db": Key(
            "float", "Every ASD line within ± this of the target's (dB).", check=_positive
        ),
        "pseudo_damage": Key("float", "Pseudo-damage ratio within 1 ± this.", check=_positive),
        "exponent": Key("float", "Basquin exponent of the pseudo-damage.", 5.0, check=_positive),
        "band": Key(
            "interval", "Band of the spectral metrics (Hz).", "the whole band", check=_band
        ),
    },
}


#: ``[target.prepare]``: how a target file is made into a target (``dfid.prepare``).
PREPARE: dict[str, Key] = {
    "detrend": Key(
        "str",
        "Remove each channel's mean or drift.",
        "constant",
        choices=("constant", "linear", "none"),
    ),
    "band": Key(
        "interval",
        "Zero-phase Butterworth band-pass (Hz), below Nyquist.",
        "none",
        check=_above_zero,
    ),
    "taper": Key("float", "Fade in and out (s).", "none", check=_positive),
    "resample": Key(
        "bool",
        "Resample to the rig's rate when the file's differs (a target file at another rate "
        "without a `[target.prepare]` table is refused).",
        True,
    ),
    "check": Key("bool", "Refuse a target with a drop-out or a spike.", True),
    "dropout": Key("float", "Shortest flat run that is a drop-out (s).", 0.1, check=_positive),
    "spike": Key(
        "float",
        "Spike threshold, in the channel's typical sample-to-sample steps.",
        10.0,
        check=_positive,
    ),
}


def default(table: str, key: str) -> object:
    """The value an absent ``[table] key`` takes, as the schema writes it, once: what the
    builders read (``table`` may be ``"target.prepare"``).

    Parameters
    ----------
    table, key : str

    Raises
    ------
    KeyError
        No such key, or its default is a description ("none", "the bench's"), not a value.
    """
    spec = (PREPARE if table == "target.prepare" else SCHEMA[table])[key]
    value = spec.default
    if value is None or (
        isinstance(value, str)
        and value not in spec.choices
        and not (spec.kind == "ridge" and value == "auto")
    ):
        raise KeyError(f"[{table}] {key} has no default value (its default: {value!r})")
    return value


def _number(v) -> bool:
    return isinstance(v, numbers.Real) and not isinstance(v, bool)


def _int_error(v) -> str | None:
    ok = isinstance(v, int) and not isinstance(v, bool)
    return None if ok else f"must be a whole number, got {v!r}"


def _float_error(v) -> str | None:
    if not _number(v):
        return f"must be a number, got {v!r}"
    return None if math.isfinite(v) else f"must be finite, got {v}"


def _ridge_error(v) -> str | None:
    if v == "auto":
        return None
    return _float_error(v) and f'must be a number ≥ 0 or "auto", got {v!r}'


def _snr_error(v) -> str | None:
    if not _number(v) or math.isnan(v) or v == -math.inf:
        return f"must be a number (dB) or inf, got {v!r}"
    return None


def _floats_error(v) -> str | None:
    values = v if isinstance(v, list) else [v]
    if not values or not all(_number(x) and math.isfinite(x) for x in values):
        return f"must be a finite number or a list of them, one per channel, got {v!r}"
    return None


def _interval_error(v) -> str | None:
    ok = isinstance(v, list) and len(v) == 2 and all(_number(x) for x in v) and v[0] < v[1]
    return None if ok else f"must be two increasing numbers [low, high], got {v!r}"


def _intervals_error(v) -> str | None:
    if not isinstance(v, list) or not v:
        return f"must be a list of [start, end] pairs (s), got {v!r}"
    for s in v:
        if _interval_error(s) or s[0] < 0:
            return f"each slice must be [start, end] with 0 ≤ start < end (s), got {s!r}"
    return None


def _of(kind: type | tuple[type, ...], words: str) -> Callable[[object], str | None]:
    return lambda v: None if isinstance(v, kind) else f"must be {words}, got {v!r}"


#: What is wrong with a value as each ``Key.kind``, or None.
_TYPE_ERRORS: dict[str, Callable[[object], str | None]] = {
    "int": _int_error,
    "float": _float_error,
    "ridge": _ridge_error,
    "snr": _snr_error,
    "bool": _of(bool, "true or false"),
    "str": _of(str, "a string"),
    "switch": _of((bool, str), "true, false or a string"),
    "strs": lambda v: (
        None
        if isinstance(v, list) and all(isinstance(x, str) for x in v)
        else f"must be a list of strings, got {v!r}"
    ),
    "table": lambda v: None if isinstance(v, dict) else "must be a table",
    "floats": _floats_error,
    "interval": _interval_error,
    "intervals": _intervals_error,
}


def _type_error(kind: str, v) -> str | None:
    """What is wrong with ``v`` as a ``kind``, or None."""
    return _TYPE_ERRORS[kind](v)


def _unknown(source: str, table: str, key: str, known) -> ConfigError:
    close = difflib.get_close_matches(key, list(known), n=1, cutoff=0.6)
    hint = f"; did you mean {close[0]!r}?" if close else f"; known: {', '.join(sorted(known))}"
    what = "table" if not table else "key"
    return ConfigError(source, table or key, "" if not table else key, f"unknown {what}{hint}")


def _check_keys(source: str, table: str, values: dict, keys: dict[str, Key]) -> None:
    for key, v in values.items():
        if key not in keys:
            raise _unknown(source, table, key, keys)
        spec = keys[key]
        problem = _type_error(spec.kind, v)
        items = v if spec.kind == "strs" else [] if isinstance(v, bool) else [v]
        for item in items if problem is None else []:
            if spec.choices and item not in spec.choices:
                close = difflib.get_close_matches(str(item), [str(c) for c in spec.choices], n=1)
                hint = f"; did you mean {close[0]!r}?" if close else ""
                allowed = ", ".join(map(str, spec.choices))
                if spec.kind == "switch":
                    allowed = f"true, false, {allowed}"
                problem = f"{item!r} is not one of {allowed}{hint}"
                break
        if problem is None and spec.check is not None:
            problem = spec.check(v)
        if problem is not None:
            raise ConfigError(source, table, key, problem)


def _check_method(source: str, spec: dict) -> None:
    name = spec.get("name", default("method", "name"))
    _check_keys(source, "method", {"name": name}, SCHEMA["method"])
    known = methods.options(name)
    for key, v in spec.items():
        if key == "name":
            continue
        if key not in known:
            raise _unknown(source, "method", key, ["name", *known])
        kinds = known[key].types
        given = _kind_of(v)
        if given not in kinds:
            raise ConfigError(
                source, "method", key, f"{name} takes {' or '.join(kinds)} here, got {v!r}"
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
        key = next((k for k in scalars if text.startswith(k)), "")
        raise ConfigError(source, "method", key, text) from None


def _kind_of(v) -> str:
    if isinstance(v, bool):
        return "bool"
    if isinstance(v, int):
        return "int"
    if isinstance(v, float):
        return "float"
    if isinstance(v, str):
        return "str"
    if isinstance(v, list):
        return "list"
    return type(v).__name__


def _exactly_one(source: str, table: str, spec: dict, keys: tuple[str, ...]) -> str:
    given = [k for k in keys if k in spec]
    if len(given) != 1:
        said = f"got {', '.join(given)}" if given else "got none"
        raise ConfigError(source, table, "", f"needs exactly one of {', '.join(keys)} ({said})")
    return given[0]


def _only_with(source: str, table: str, spec: dict, key: str, needs: str, what: str) -> None:
    if key in spec and needs not in spec:
        raise ConfigError(source, table, key, f"applies only {what}")


def validate(raw: dict, source: str | Path = "<config>") -> None:
    """Check a parsed campaign configuration against :data:`SCHEMA` and its cross-key rules.

    Parameters
    ----------
    raw : dict
        The TOML document.
    source : str or Path
        The file it came from, for the messages.

    Raises
    ------
    ConfigError
        The first problem found, naming the table and the key.
    """
    source = str(source)
    for table, value in raw.items():
        if table not in SCHEMA:
            raise _unknown(source, "", table, SCHEMA)
        if not isinstance(value, dict):
            raise ConfigError(source, table, "", "must be a table")
    t = {name: raw.get(name, {}) for name in SCHEMA}
    for table in ("rig", "target", "model", "limits", "response_limits", "gate", "run", "stop"):
        _check_keys(source, table, t[table], SCHEMA[table])
    _check_method(source, t["method"])

    kind = _check_rig(source, t["rig"])
    _check_target(source, t["target"], t["rig"], kind)
    _check_model(source, t["model"], kind)

    _check_limits(source, t["limits"])
    if t["response_limits"]:
        try:
            ResponseLimits(**t["response_limits"])
        except (ParameterError, ShapeError) as exc:
            raise ConfigError(source, "response_limits", "", str(exc)) from None


def _check_rig(source: str, rig: dict) -> str:
    """``[rig]``'s rules between keys; its kind: bench, acoustic or factory."""
    kind = _exactly_one(source, "rig", rig, ("bench", "acoustic", "factory"))
    _only_with(source, "rig", rig, "snr_db", "bench", "to a bench")
    _only_with(source, "rig", rig, "layout", "acoustic", "to the acoustic room")
    if "options" in rig and kind == "acoustic":
        raise ConfigError(source, "rig", "options", "applies to a factory or a bench")
    if kind == "bench" and rig["bench"] == "random_mimo" and "options" not in rig:
        raise ConfigError(
            source, "rig", "options", "random_mimo needs n_outputs, n_inputs and order"
        )
    return kind


def _check_target(source: str, target: dict, rig: dict, kind: str) -> None:
    """``[target]``'s rules, against the rig's kind."""
    which = _exactly_one(source, "target", target, ("service", "lap", "acoustic", "file"))
    if which in ("service", "lap"):
        if target[which] is not True:
            raise ConfigError(source, "target", which, "must be true when given")
        if kind != "bench":
            raise ConfigError(source, "target", which, "needs a bench rig")
    if which == "service":
        if not BENCHES[rig["bench"]].service:
            raise ConfigError(
                source,
                "target",
                "service",
                f"the {rig['bench']} bench has no service target: use lap = true (a random lap)",
            )
    if "seed" in target and which not in ("service", "lap"):
        raise ConfigError(source, "target", "seed", "applies to a service or lap target")
    _only_with(source, "target", target, "prepare", "file", "to a target file")
    if "prepare" in target:
        _check_keys(source, "target.prepare", target["prepare"], PREPARE)
    if which == "acoustic" and kind != "acoustic":
        raise ConfigError(source, "target", "acoustic", "needs an acoustic rig")


def _check_model(source: str, model: dict, kind: str) -> None:
    """``[model]``'s rules, against the rig's kind."""
    if "file" in model:
        extra = sorted(set(model) - {"file"})
        if extra:
            raise ConfigError(source, "model", extra[0], "does not apply to a model read from file")
    else:
        if kind == "factory" and "drive" not in model:
            raise ConfigError(source, "model", "", "a factory rig needs file or drive")
        if kind == "acoustic" and "compare" in model:
            raise ConfigError(source, "model", "compare", "applies to a bench or a [model] drive")
        if kind == "acoustic" and "noise_floor" in model:
            raise ConfigError(
                source, "model", "noise_floor", "applies to a bench or a [model] drive"
            )
        if kind == "acoustic" and "drive" in model:
            raise ConfigError(source, "model", "drive", "the acoustic room is identified by chirps")
        identify = model.get("identify", default("model", "identify"))
        used = {identify, *model.get("compare", [])}
        if identify in model.get("compare", []):
            raise ConfigError(source, "model", "compare", "names the identify method itself")
        for key, how in (("passes", "lms"), ("safety", "lms"), ("ridge", "lstsq")):
            if key in model and how not in used:
                raise ConfigError(source, "model", key, f"applies when {how!r} identifies")
        for key in ("seconds", "seed"):
            if key in model and "drive" in model:
                raise ConfigError(
                    source, "model", key, "applies to the rig's own drive, not to [model] drive"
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


def markdown() -> str:
    """``docs/config.md``: every table and key, and every method's options."""
    lines = [
        "# Campaign configuration",
        "",
        "<!-- Generated by `python tools/config_doc.py` from `dfid.campaign.spec`; a test keeps it "
        "current. -->",
        "",
        "A campaign is a TOML file that `dfid replicate CONFIG.toml` runs. Every table and key",
        "is listed here; anything else is an error (with a suggestion), and so is a value of",
        "the wrong type or out of range. All of it is checked before the rig moves. Paths are",
        "relative to the TOML file.",
        "",
        "Rules between keys: `[rig]` takes exactly one of `bench`, `acoustic`, `factory`;",
        "`[target]` exactly one of `service`, `lap`, `acoustic`, `file` (`service` and `lap`",
        "need a bench, `service` one that has it); `[model] file` excludes the identification",
        "keys, and a factory rig needs `[model] file` or `drive`; `[limits] min` < `max` on",
        "every channel, and both admit zero (the first run plays zeros).",
        "",
        "When a campaign stops: after `[run] iterations` rig runs, or as soon as the last",
        "accepted run meets `[run] tol_db` or every bound of `[stop]`, **whichever comes",
        "first**. `tol_db` and `[stop]` do not wait for each other: a `[stop]` bound that a",
        "run meets ends the campaign even if its NEE is above `tol_db` (give only the one you",
        "mean, or make `[stop]` as strict as you need). During a level ramp, neither applies",
        "until full level.",
        "",
    ]
    for table, keys in [*SCHEMA.items(), ("target.prepare", PREPARE)]:
        lines += [f"## [{table}]", "", "| key | type | default | meaning |", "|---|---|---|---|"]
        for key, spec in keys.items():
            kind = _KIND_WORDS.get(spec.kind, spec.kind)
            if spec.choices:
                kind += ": " + ", ".join(f"`{c}`" for c in spec.choices)
            default = (
                ""
                if spec.default is None
                else _show(spec.default, spec.kind in ("str", "switch", "ridge"))
            )
            lines.append(f"| `{key}` | {kind} | {default} | {_plain(spec.doc)} |")
        lines.append("")
    lines += [
        "## Method options",
        "",
        "The other keys of `[method]` are the chosen method's options.",
        "",
    ]
    for name, cls in methods.METHODS.items():
        lines += [
            f"### `{name}`: {cls.__name__}",
            "",
            "| key | type | default | meaning |",
            "|---|---|---|---|",
        ]
        for key, option in methods.options(name).items():
            kinds = " or ".join(
                k for k in option.types if k != "int" or "float" not in option.types
            )
            literal = "str" in option.types
            default = "" if option.default is None else _show(option.default, literal)
            lines.append(f"| `{key}` | {kinds} | {default} | {_plain(option.doc, cls)} |")
        lines.append("")
    return "\n".join(lines)


def _plain(doc: str, cls: type | None = None) -> str:
    """A docstring's reStructuredText as Markdown: roles (``:func:`x```) and double
    backquotes as code, a method's own ``:meth:`solve``` as ``Class.solve``, and "see above"
    (the class's docstring, not on this page) as where to find it."""
    import re

    def role(match: re.Match) -> str:
        name = match.group(2).lstrip("~")
        if match.group(1) == "meth" and "." not in name and cls is not None:
            name = f"{cls.__name__}.{name}"
        return f"`{name}`"

    text = re.sub(r":(func|class|meth|data|attr|mod|exc):`([^`]+)`", role, doc)
    text = re.sub(r"``([^`]+)``", r"`\1`", text)
    if cls is not None:
        where = f"`dfid.{cls.__name__}`'s docstring"
        text = re.sub(r"\bsee above\b", f"see {where}", text)
    return text


def _show(v: object, literal_strings: bool) -> str:
    if isinstance(v, bool):
        return "`true`" if v else "`false`"
    if isinstance(v, (int, float)):
        return f"`{v:g}`" if isinstance(v, float) else f"`{v}`"
    if isinstance(v, str) and literal_strings:
        return f'`"{v}"`'
    return str(v)


_KIND_WORDS = {
    "floats": "number, or list (per channel)",
    "strs": "list of str",
    "switch": "bool, or str",
    "snr": "number, or inf",
    "ridge": 'number, or "auto"',
    "interval": "[low, high]",
    "intervals": "list of [start, end]",
}
