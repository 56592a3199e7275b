"""An edit as data: the kept intervals of the original and the crossfades that join them,
applied to any record of the original's length, and its JSON edit list."""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .._arrays import as_signal, positive_float
from ..exceptions import FileFormatError, ParameterError, ShapeError
from ..io import atomic_write

#: The Basquin exponents every channel's damage is kept at by default: the usual range,
#: welded steel (3) to components (8).
EXPONENTS = (3.0, 4.0, 5.0, 6.0, 7.0, 8.0)
#: The share of every channel's pseudo-damage, at every exponent, that an edit keeps.
KEEP_DAMAGE = 0.95

#: How far either side of a join its re-iteration adapts, in the model's lengths: a join's
#: drive rings in the response for one model length, and the drive that undoes it reaches
#: about one more. On the 7-post (1 s model, guide section 10) ± 1 s left the joins at
#: -22.4 dB, ± 2 s at -23.5 and ± 3 s at -19.5, against the full campaign's -24.5.
MARGIN_MODELS = 2.0

_FORMAT = "dfid edit"


_VERSION = 1


@dataclass(frozen=True)
class Edit:
    """A fatigue edit: which stretches of the original are kept and how they are joined.

    Attributes
    ----------
    fs : float
        Hz.
    samples : int
        The original's length.
    kept : tuple of (int, int)
        The kept intervals ``[start, stop)`` in the original's samples, in order.
    joins : tuple of int
        Samples of the crossfade after each kept interval but the last.
    exponents : tuple of float
    keep_damage : float
        The share asked for.
    window : int
        Samples per damage window.
    """

    fs: float
    samples: int
    kept: tuple[tuple[int, int], ...]
    joins: tuple[int, ...]
    exponents: tuple[float, ...] = EXPONENTS
    keep_damage: float = KEEP_DAMAGE
    window: int = 0

    def __post_init__(self) -> None:
        positive_float(self.fs, "fs")
        if len(self.joins) != max(len(self.kept) - 1, 0) or not self.kept:
            raise ParameterError("an edit needs kept intervals and one join between each two")
        last = 0
        for start, stop in self.kept:
            if not last <= start < stop <= self.samples:
                raise ParameterError(
                    f"kept interval [{start}, {stop}) is not in order within 0..{self.samples}"
                )
            last = stop
        if any(j < 2 for j in self.joins):
            raise ParameterError("every join needs at least 2 samples")
        for (_, stop), join, (start, _) in zip(self.kept, self.joins, self.kept[1:], strict=False):
            if start - stop < 2 * join:  # a join takes its two ends from the gap
                raise ParameterError(f"the gap [{stop}, {start}) is shorter than its join's ends")

    @property
    def length(self) -> int:
        """Samples of the edited record."""
        return sum(b - a for a, b in self.kept) + sum(self.joins)

    @property
    def shortened(self) -> float:
        """The share of the original's duration the edit removes."""
        return 1.0 - self.length / self.samples

    def apply(self, signal: object) -> np.ndarray:
        """The edit applied to ``signal`` (the original, or another record of its length,
        such as its drive): the kept stretches, joined by the crossfades.

        Parameters
        ----------
        signal : array_like, shape (samples, channels)

        Returns
        -------
        ndarray, shape (length, channels)
        """
        x = as_signal(signal, "signal")
        if x.shape[0] != self.samples:
            raise ShapeError(
                f"the edit was made on {self.samples} samples; this record has {x.shape[0]}"
            )
        return self._assemble(x, 0)

    def _assemble(self, x: np.ndarray, axis: int) -> np.ndarray:
        """The kept stretches of ``x`` (time along ``axis``) and the joins between them."""
        parts = []
        for i, (start, stop) in enumerate(self.kept):
            parts.append(x[(slice(None),) * axis + (slice(start, stop),)])
            if i < len(self.joins):
                parts.append(_bridge(x, stop, self.kept[i + 1][0], self.joins[i], axis))
        return np.concatenate(parts, axis=axis)

    def joins_at(self) -> list[tuple[int, int]]:
        """Each join's ``[start, stop)`` in the edited record's samples."""
        out, at = [], 0
        for (start, stop), join in zip(self.kept, self.joins, strict=False):
            at += stop - start
            out.append((at, at + join))
            at += join
        return out

    def slices(self, margin: float) -> list[tuple[float, float]]:
        """The joins with ``margin`` seconds either side, merged where they meet, in the
        edited record's seconds: the slices to iterate after the edit
        (``replicate(..., slices=...)``), the drive outside them left bit for bit.

        Parameters
        ----------
        margin : float
            Seconds: :func:`join_margin` of the model the joins are iterated with.
        """
        margin = positive_float(margin, "margin", allow_zero=True)
        end = self.length / self.fs
        out: list[list[float]] = []
        for a, b in self.joins_at():
            lo, hi = max(0.0, a / self.fs - margin), min(end, b / self.fs + margin)
            if out and lo <= out[-1][1]:
                out[-1][1] = hi
            else:
                out.append([lo, hi])
        return [(lo, hi) for lo, hi in out]

    def to_dict(self) -> dict:
        """The edit list as JSON-ready data (seconds beside the samples, for reading)."""
        return {
            "format": _FORMAT,
            "version": _VERSION,
            "fs": self.fs,
            "samples": self.samples,
            "kept": [list(k) for k in self.kept],
            "kept_seconds": [[a / self.fs, b / self.fs] for a, b in self.kept],
            "joins": list(self.joins),
            "exponents": list(self.exponents),
            "keep_damage": self.keep_damage,
            "window": self.window,
            "length": self.length,
        }

    def write(self, path: str | os.PathLike) -> None:
        """Write the edit list as JSON (atomically).

        Parameters
        ----------
        path : path
        """
        fields = ",\n".join(f" {json.dumps(k)}: {json.dumps(v)}" for k, v in self.to_dict().items())
        atomic_write(Path(path), ("{\n" + fields + "\n}\n").encode())

    @classmethod
    def read(cls, path: str | os.PathLike) -> Edit:
        """Read an edit list written by :meth:`write` (data only; checked).

        Parameters
        ----------
        path : path

        Raises
        ------
        FileFormatError
            Not an edit list, or one that does not hold together.
        """
        path = Path(path)
        if path.stat().st_size > 64 << 20:
            raise FileFormatError(f"{path}: too large for an edit list")
        try:
            raw = json.loads(path.read_text())
        except (UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise FileFormatError(f"{path}: not JSON ({exc})") from None
        if not isinstance(raw, dict) or raw.get("format") != _FORMAT:
            raise FileFormatError(f"{path}: not a dfid edit list")
        if raw.get("version") != _VERSION:
            raise FileFormatError(f"{path}: edit list version {raw.get('version')!r} is not 1")
        try:
            return cls(
                fs=float(raw["fs"]),
                samples=_count(raw["samples"]),
                kept=tuple((_count(a), _count(b)) for a, b in raw["kept"]),
                joins=tuple(_count(j) for j in raw["joins"]),
                exponents=tuple(float(m) for m in raw["exponents"]),
                keep_damage=float(raw["keep_damage"]),
                window=_count(raw.get("window", 0)),
            )
        except (KeyError, TypeError, ValueError, ParameterError) as exc:
            raise FileFormatError(f"{path}: a damaged edit list ({exc})") from None


def join_margin(taps: int, fs: float) -> float:
    """The margin (s) either side of each join that :meth:`Edit.slices` is given for a model
    of ``taps`` taps at ``fs``: :data:`MARGIN_MODELS` of its lengths.

    Parameters
    ----------
    taps : int
    fs : float
        Hz.
    """
    return MARGIN_MODELS * positive_float(taps, "taps") / positive_float(fs, "fs")


def _count(value: object) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < 0:
        raise ValueError(f"{value!r} is not a sample count")
    return value


def _fade(n: int) -> np.ndarray:
    """A raised cosine from 0 to 1 over ``n`` samples, both ends included."""
    return 0.5 - 0.5 * np.cos(np.pi * np.arange(n) / (n - 1))


def _bridge(x: np.ndarray, stop: int, start: int, join: int, axis: int = 0) -> np.ndarray:
    """The crossfade from ``x[stop:stop + join]`` to ``x[start - join:start]`` (time along
    ``axis``)."""
    shape = [1] * x.ndim
    shape[axis] = join
    w = _fade(join).reshape(shape)
    lead = (slice(None),) * axis
    after = x[lead + (slice(stop, stop + join),)]
    before = x[lead + (slice(start - join, start),)]
    return (1.0 - w) * after + w * before
