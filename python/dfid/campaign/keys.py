"""The vocabulary of the campaign file's schema: what a key is (its kind, doc, default,
choices and range), the error that names the file, table and key, and the checks of a value
against its key. :mod:`dfid.campaign.spec` declares the tables with it."""

from __future__ import annotations

import dataclasses
import difflib
import math
import numbers
import tomllib
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

from ..exceptions import ParameterError

__all__ = ["ConfigError", "Key", "Table", "key", "keys_of", "read_toml", "required"]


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


def read_toml(path: Path, tables: tuple[str, ...] | None = None, has: str = "") -> tuple[str, dict]:
    """A TOML file's text and contents, with its tables among ``tables`` (when given).

    Parameters
    ----------
    path : Path
    tables : tuple of str, optional
        The tables the file may have.
    has : str
        What the file has, for the message on another table ("a sweep has [sweep], ...").

    Raises
    ------
    ConfigError
        No such file, a folder, unreadable, not TOML, or a table not in ``tables``.
    """
    source = str(path)
    try:
        text = path.read_text()
        raw = tomllib.loads(text)
    except IsADirectoryError:
        raise ConfigError(source, "", "", "is a folder, not a TOML file") from None
    except FileNotFoundError:
        raise ConfigError(source, "", "", "no such file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(source, "", "", f"cannot be read: {exc}") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(source, "", "", f"not valid TOML ({exc})") from None
    unknown_tables = [t for t in raw if tables is not None and t not in tables]
    if unknown_tables:
        raise ConfigError(source, unknown_tables[0], "", f"unknown table; {has}")
    return text, raw


@dataclass(frozen=True)
class Key:
    """One key of a table.

    Attributes
    ----------
    kind : str
        ``int``, ``float``, ``bool``, ``str``, ``strs`` (a list of strings), ``floats`` (a
        number, or a list of one per channel), ``interval`` (two increasing numbers),
        ``intervals`` (a list of them), ``table`` (free-form keys), ``snr`` (a number, or
        ``inf`` for none), ``ridge`` (a number or ``"auto"``) or ``switch`` (a bool or one of
        ``choices``).
    doc : str
    default : object
        What an absent key means: the value the builders read, or words for the docs
        ("none", "the bench's") when no one value stands for it.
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

    @property
    def has_value(self) -> bool:
        """Whether :attr:`default` is a value (not None, nor words for the docs)."""
        value = self.default
        if value is None:
            return False
        if isinstance(value, str):
            return value in self.choices or (self.kind == "ridge" and value == "auto")
        return True


class Table:
    """What each table and kind says of itself: its table's name, the key that names the
    kind (None: the table's kind when no other is named), the kind in words, and whether
    ``dfid resume --config`` may change it."""

    TABLE: ClassVar[str]
    KIND: ClassVar[str | None] = None
    NAMED: ClassVar[str] = ""
    AMENDABLE: ClassVar[bool] = False

    def values(self, *leave: str) -> dict[str, Any]:
        """The keys that hold a value (not None), as keyword arguments, but ``leave``.

        Parameters
        ----------
        *leave : str
        """
        return {
            f.name: getattr(self, f.name)
            for f in dataclasses.fields(self)  # type: ignore[arg-type]
            if f.name not in leave and getattr(self, f.name) is not None
        }


def key(
    kind: str,
    doc: str,
    default: object = None,
    *,
    words: str | None = None,
    choices: tuple = (),
    check: Callable[[object], str | None] | None = None,
) -> Any:
    """A table's field: an optional key.

    Parameters
    ----------
    kind, doc : str
    choices : tuple
    check : callable, optional
        As :class:`Key`'s.
    default : object
        The field's value when the key is absent (None: absent means none).
    words : str, optional
        What the docs say of an absent key when ``default`` (None) says nothing.
    """
    spec = Key(kind, doc, default if words is None else words, choices=choices, check=check)
    if kind == "table":
        return field(default_factory=dict, metadata={"key": spec})
    return field(default=default, metadata={"key": spec})


def required(
    kind: str,
    doc: str,
    *,
    choices: tuple = (),
    check: Callable[[object], str | None] | None = None,
) -> Any:
    """A table's field that its kind cannot go without (``[rig] bench`` of a bench).

    Parameters
    ----------
    kind, doc : str
    choices : tuple
    check : callable, optional
        As :class:`Key`'s.
    """
    return field(metadata={"key": Key(kind, doc, choices=choices, check=check)})


def keys_of(cls: type) -> dict[str, Key]:
    """A table class's keys, in the order it declares them.

    Parameters
    ----------
    cls : type
        A dataclass made with :func:`key` and :func:`required`.
    """
    return {f.name: f.metadata["key"] for f in dataclasses.fields(cls) if "key" in f.metadata}


def at_least(low: float) -> Callable[[object], str | None]:
    def check(v):
        return None if _all(v, lambda x: x >= low) else f"must be at least {low:g}, got {v}"

    return check


def positive(v) -> str | None:
    return None if _all(v, lambda x: x > 0) else f"must be positive, got {v}"


def ramp_levels(v) -> str | None:
    levels = v if isinstance(v, list) else [v]
    if not all(0 < x <= 1 for x in levels):
        return f"every level must be in (0, 1], got {v}"
    if any(b < a for a, b in zip(levels, levels[1:], strict=False)):
        return f"levels must not decrease, got {v}"
    return None


def above_zero(v) -> str | None:
    return None if v[0] > 0 else f"must start above 0 Hz, got {v}"


def fraction(v) -> str | None:
    return None if 0 < v <= 1 else f"must be in (0, 1], got {v}"


def negative(v) -> str | None:
    return None if v < 0 else f"must be negative (dB below the target), got {v}"


def factory(v) -> str | None:
    module, _, name = str(v).partition(":")
    return None if module and name else f"must read 'module:function', got {v!r}"


def band(v) -> str | None:
    return None if v[0] >= 0 else f"must start at 0 Hz or above, got {v}"


def _all(v, test) -> bool:
    return all(test(x) for x in (v if isinstance(v, list) else [v]))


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


def type_error(kind: str, v) -> str | None:
    """What is wrong with ``v`` as a ``kind``, or None.

    Parameters
    ----------
    kind : str
        A :class:`Key` kind.
    v : object
    """
    return _TYPE_ERRORS[kind](v)


def unknown(source: str, table: str, name: str, known) -> ConfigError:
    """The error for a table (``table`` empty) or key ``name`` that is not in ``known``,
    with the closest known name.

    Parameters
    ----------
    source, table, name : str
    known : iterable of str
    """
    close = difflib.get_close_matches(name, list(known), n=1, cutoff=0.6)
    hint = f"; did you mean {close[0]!r}?" if close else f"; known: {', '.join(sorted(known))}"
    what = "table" if not table else "key"
    return ConfigError(source, table or name, "" if not table else name, f"unknown {what}{hint}")


def check_keys(source: str, table: str, values: dict, keys: dict[str, Key]) -> None:
    """Raise on the first of ``values`` that is not one of ``keys``, not of its kind, not
    one of its choices or out of its range.

    Parameters
    ----------
    source, table : str
    values : dict
        The table as the TOML gave it.
    keys : dict of str to Key
    """
    for name, v in values.items():
        if name not in keys:
            raise unknown(source, table, name, keys)
        spec = keys[name]
        problem = type_error(spec.kind, v) or _choice_error(spec, v)
        if problem is None and spec.check is not None:
            problem = spec.check(v)
        if problem is not None:
            raise ConfigError(source, table, name, problem)


def _choice_error(spec: Key, v) -> str | None:
    if not spec.choices:
        return None
    items = v if spec.kind == "strs" else [] if isinstance(v, bool) else [v]
    for item in items:
        if item not in spec.choices:
            close = difflib.get_close_matches(str(item), [str(c) for c in spec.choices], n=1)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            allowed = ", ".join(map(str, spec.choices))
            if spec.kind == "switch":
                allowed = f"true, false, {allowed}"
            return f"{item!r} is not one of {allowed}{hint}"
    return None
