"""Fatigue-sensitive editing: a multi-channel record shortened by the stretches that carry
little pseudo-damage on every channel.

The method is the one the durability literature and nCode's fatigue editing describe:

1. each channel's rainflow cycles are placed in time (:func:`dfid.metrics.damage_in_time`:
   a cycle's Basquin damage ``n S^m`` split between the windows of its two reversals), for
   every exponent ``m`` asked for;
2. the windows kept are the fewest (the least time) whose shares of every channel's damage
   at every exponent each add up to ``keep_damage``: a covering linear programme over the
   windows (HiGHS), whose solution has at most one fractional window per constraint, kept
   whole; the windows that hold each channel's global peak and valley are always kept, and
   so are the record's first and last join length (its start and end state);
3. the cut times are the same on every channel, so the channels stay in phase; a gap too
   short to be worth a join is kept;
4. each join is a crossfade over ``join`` seconds from the material just after the kept
   stretch to the material just before the next (raised cosine): it is continuous with both
   sides, and its values are blends of removed, low-damage samples, so it adds no cycle
   bigger than the ones around it;
5. the edited record's damage is measured by rainflow again, and the programme's goal is
   searched (a few edits) for the least that still keeps ``keep_damage`` on every channel
   at every exponent: a cut can break a cycle whose reversals were kept apart, and a join
   pairs reversals anew.

The edit list (:class:`Edit`, JSON) holds the kept intervals in the original's samples and
each join's length, so that the same cut can be checked, or applied to another record of
the same length: the drive iterated for the original (:meth:`Edit.apply`), whose joins are
then iterated alone (:meth:`Edit.slices` for :func:`dfid.replicate`).
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ._arrays import as_signal, positive_float, warn_user
from ._lazy import lazy
from .exceptions import FileFormatError, ParameterError, ShapeError
from .io import atomic_write
from .limits import DriveLimits
from .metrics import damage_in_time, welch
from .metrics.errors import _rows
from .metrics.fatigue import damage_of_rows_in_time

if TYPE_CHECKING:
    import scipy.optimize
else:
    scipy = lazy("scipy")

__all__ = [
    "EXPONENTS",
    "JOIN",
    "KEEP_DAMAGE",
    "WINDOW",
    "Edit",
    "EditWarning",
    "edit_summary",
    "fatigue_edit",
]

#: The Basquin exponents every channel's damage is kept at by default: the usual range,
#: welded steel (3) to components (8).
EXPONENTS = (3.0, 4.0, 5.0, 6.0, 7.0, 8.0)
#: The share of every channel's pseudo-damage, at every exponent, that an edit keeps.
KEEP_DAMAGE = 0.95
#: Seconds per damage window, and of each join's crossfade: chosen on the worst case of
#: ``benches/python/editing.py``'s matrix (16 road loads of 20 minutes, 7-post and 6-channel;
#: 0.25 s and 0.1 s cut 24.3 % of the hardest road, 0.5 and 0.25 s 21.1 %, 1 and 0.5 s
#: 22.1 %), at the price of more joins (a median of 195 against 84 and 38).
WINDOW = 0.25
JOIN = 0.1
#: Seconds either side of a join whose values it must stay within.
CONTEXT = 2.0

_FORMAT = "dfid edit"
_VERSION = 1
#: Edits made, at most, in the search for the programme's goal.
_ATTEMPTS = 6


class EditWarning(UserWarning):
    """An edit could not cut the record as asked (it keeps more than it had to)."""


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
            parts.append(np.take(x, np.arange(start, stop), axis=axis))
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

    def slices(self, margin: float = 0.5) -> list[tuple[float, float]]:
        """The joins with ``margin`` seconds either side, merged where they meet, in the
        edited record's seconds: the slices to iterate after the edit
        (``replicate(..., slices=...)``), the drive outside them left bit for bit.

        Parameters
        ----------
        margin : float
            Seconds; a model's settling time is a good choice.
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
    after = np.take(x, np.arange(stop, stop + join), axis=axis)
    before = np.take(x, np.arange(start - join, start), axis=axis)
    return (1.0 - w) * after + w * before


def _intervals(keep: np.ndarray, window: int, samples: int, join: int) -> list[list[int]]:
    """Kept windows as sample intervals, with the record's ends, and the gaps too short for
    a join (which takes ``join`` samples from each end of its gap) filled."""
    out: list[list[int]] = [[0, join]]
    for w in np.flatnonzero(keep):
        a, b = int(w) * window, min((int(w) + 1) * window, samples)
        if a - out[-1][1] < 2 * join:
            out[-1][1] = max(out[-1][1], b)
        else:
            out.append([a, b])
    if samples - join - out[-1][1] < 2 * join:
        out[-1][1] = samples
    else:
        out.append([samples - join, samples])
    return out


def _envelope_ok(edit: Edit, rows: np.ndarray) -> list[bool]:
    """Per join of the edited record ``rows`` ``(channels, length)``: its values lie within
    those of the :data:`CONTEXT` seconds either side of it (per channel), so that a cycle it
    takes part in is no bigger than the ones around it."""
    reach = max(1, round(CONTEXT * edit.fs))
    ok = []
    for a, b in edit.joins_at():
        left, right, bridge = rows[:, max(a - reach, 0) : a], rows[:, b : b + reach], rows[:, a:b]
        low = np.minimum(left.min(axis=1), right.min(axis=1))
        high = np.maximum(left.max(axis=1), right.max(axis=1))
        ok.append(bool(np.all(bridge.min(axis=1) >= low) and np.all(bridge.max(axis=1) <= high)))
    return ok


def _join_limits(limits: DriveLimits | None) -> DriveLimits | None:
    """The limits a join must keep: stroke and rate (an RMS over a join means nothing)."""
    if limits is None:
        return None
    return DriveLimits(min=limits.min, max=limits.max, max_rate=limits.max_rate)


def _join_breaks(drive: np.ndarray, edit: Edit, limits: DriveLimits, fs: float) -> list[bool]:
    """Per join: whether the edited drive breaks ``limits`` across it."""
    joined = edit.apply(drive)
    out = []
    for a, b in edit.joins_at():
        out.append(bool(limits.violations(joined[max(a - 1, 0) : b + 1], fs)))
    return out


def fatigue_edit(
    signal: object,
    fs: float,
    *,
    keep_damage: float = KEEP_DAMAGE,
    exponents: object = EXPONENTS,
    window: float = WINDOW,
    join: float = JOIN,
    drive: object | None = None,
    limits: DriveLimits | None = None,
) -> Edit:
    """The fatigue edit of ``signal``: the shortest cut (at the window's resolution) that
    keeps ``keep_damage`` of every channel's pseudo-damage at every exponent, every
    channel's global peak and valley, and the record's first and last ``join`` seconds
    (see the module docstring for the method).

    Parameters
    ----------
    signal : array_like, shape (samples, channels)
        The record to shorten (a target: the responses measured in service).
    fs : float
        Hz.
    keep_damage : float
        In (0, 1].
    exponents : sequence of float
        Basquin exponents; the damage is kept at each.
    window : float
        Seconds per damage window: the edit's resolution.
    join : float
        Seconds of each join's crossfade.
    drive : array_like, shape (samples, n_inputs), optional
        A drive of the same record (one iterated for it) that the edit will be applied to:
        with ``limits``, a join over which the edited drive would break the limits is made
        longer, or its gap kept.
    limits : DriveLimits, optional
        The rig's limits for ``drive`` (stroke and rate; the RMS is not a join's).

    Returns
    -------
    Edit

    Warns
    -----
    EditWarning
        The damage could not be kept by cutting: the record is returned whole or nearly.
    """
    x = as_signal(signal, "signal")
    fs = positive_float(fs, "fs")
    keep = positive_float(keep_damage, "keep_damage")
    if keep > 1:
        raise ParameterError(f"keep_damage is a share, in (0, 1], got {keep_damage}")
    ms = tuple(float(m) for m in np.atleast_1d(np.asarray(exponents, dtype=float)))
    n = x.shape[0]
    w = max(1, round(positive_float(window, "window") * fs))
    j = max(2, round(positive_float(join, "join") * fs))
    if n < 8 * j:
        raise ParameterError(
            f"the record is {n} samples, too short to edit with joins of {j} samples"
        )
    u = None if drive is None else as_signal(drive, "drive")
    if u is not None and u.shape[0] != n:
        raise ShapeError(f"the drive has {u.shape[0]} samples; the signal {n}")
    bound = _join_limits(limits) if u is not None else None
    rows = _rows(x)  # (channels, samples): every edit below is assembled from these
    damage = damage_of_rows_in_time(rows, w, np.asarray(ms))  # (windows, channels, exponents)
    total = damage.sum(axis=0)
    live = total > 0  # a constant channel has no damage to keep
    share = np.where(live, damage / np.where(live, total, 1.0), 0.0)
    must = np.zeros(share.shape[0], bool)
    must[np.concatenate([x.argmax(axis=0), x.argmin(axis=0)]) // w] = True
    # The LP's goal is searched for the least that still measures keep_damage: a cut breaks
    # some cycles (below the goal) and the joins pair others anew (above it).
    best: Edit | None = None
    low, high, goal = 0.0, 1.0, keep
    for _ in range(_ATTEMPTS):
        chosen = _select(share[:, live], must, goal)
        edit, edited = _joined(rows, u, bound, fs, chosen, w, j, n, ms, keep)
        kept = float(_damage_kept(edited, ms, total).min())
        if kept >= keep:
            if best is None or edit.length < best.length:
                best = edit
            high = goal
            goal = max(low, goal - (kept - keep)) if kept - keep > 2e-3 else 0.5 * (low + goal)
        else:
            if goal >= 1.0:
                break
            low = goal
            goal = min(high, goal + (keep - kept) + 1e-3) if best is None else 0.5 * (goal + high)
        if high - low < 2e-3:
            break
    if best is not None:
        return best
    warn_user(
        f"the edit could not keep {keep:.0%} of every channel's damage by cutting: the "
        "record is kept whole",
        EditWarning,
    )
    return Edit(fs, n, ((0, n),), (), ms, keep, w)


def _select(share: np.ndarray, must: np.ndarray, goal: float) -> np.ndarray:
    """The fewest windows whose shares ``(windows, constraints)`` each sum to ``goal``,
    ``must`` among them: the covering LP ``min Σ x`` s.t. ``shareᵀ x ≥ goal``, ``0 ≤ x ≤ 1``
    (``x = 1`` on ``must``), every window with ``x > 0`` kept."""
    if share.shape[1] == 0:
        return must.copy()
    lower = must.astype(float)
    result = scipy.optimize.linprog(
        np.ones(share.shape[0]),
        A_ub=-share.T,
        b_ub=np.full(share.shape[1], -goal),
        bounds=np.column_stack([lower, np.ones(share.shape[0])]),
        method="highs",
    )
    if result.status != 0:  # only a goal above what the windows hold: keep them all
        return np.ones(share.shape[0], bool)
    return (result.x > 1e-9) | must


def _joined(
    rows: np.ndarray,
    u: np.ndarray | None,
    bound: DriveLimits | None,
    fs: float,
    chosen: np.ndarray,
    window: int,
    join: int,
    samples: int,
    exponents: tuple[float, ...],
    keep: float,
) -> tuple[Edit, np.ndarray]:
    """The edit of the windows ``chosen``, and the edited ``rows``. A join that would leave
    its neighbours' values, or over which the drive would break the limits, is made twice as
    long (up to 8 times ``join``), and its gap kept where no length does."""

    def make(intervals: list[list[int]], joins: list[int]) -> Edit:
        kept = tuple((a, b) for a, b in intervals)
        return Edit(fs, samples, kept, tuple(joins), exponents, keep, window)

    intervals = _intervals(chosen, window, samples, join)
    joins = [join] * (len(intervals) - 1)
    attempt = 0
    while True:  # ends: from the fifth pass on, every failed join's gap is kept
        edit = make(intervals, joins)
        edited = edit._assemble(rows, 1)
        bad = [not ok for ok in _envelope_ok(edit, edited)]
        if bound is not None and u is not None:
            bad = [a or b for a, b in zip(bad, _join_breaks(u, edit, bound, fs), strict=True)]
        if not any(bad):
            return edit, edited
        merged: list[list[int]] = [list(intervals[0])]
        lengths: list[int] = []
        for i, failed in enumerate(bad):
            nxt = list(intervals[i + 1])
            length = 2 * joins[i] if failed else joins[i]
            last = attempt >= 4 and failed
            if last or length > 8 * join or nxt[0] - merged[-1][1] < 2 * length:
                merged[-1][1] = nxt[1]  # no join will do: the gap stays
            else:
                merged.append(nxt)
                lengths.append(length)
        intervals, joins = merged, lengths
        attempt += 1


def _damage_kept(edited: np.ndarray, exponents: tuple[float, ...], total: np.ndarray) -> np.ndarray:
    """The damage of the edited record ``edited`` ``(channels, length)`` over the
    original's, ``(channels, exponents)``; 1 for a channel with none."""
    now = damage_of_rows_in_time(edited, edited.shape[1], np.asarray(exponents))[0]
    return np.where(total > 0, now / np.where(total > 0, total, 1.0), 1.0)


def edit_summary(
    original: object,
    edit: Edit,
    *,
    band: tuple[float, float] | None = None,
) -> dict:
    """What an edit kept, measured on the original and the edited record.

    Parameters
    ----------
    original : array_like, shape (samples, channels)
    edit : Edit
    band : (float, float), optional
        Hz, for the spectra (default 0 to half the sample rate).

    Returns
    -------
    dict
        ``shortened`` (share of the duration removed), ``seconds`` (before, after),
        ``joins``, ``damage_kept`` ``(channels, exponents)``, ``extremes_kept`` per
        channel (its global peak and valley are in the edit, unchanged),
        ``asd_level_db`` per channel (the in-band mean ASD change: removing quiet stretches
        raises the average), ``asd_shape_db`` per channel (the largest in-band change of the
        ASD beyond that level change, over 1/6-octave bands), ``joins_within`` (every join
        within its neighbours' values).
    """
    x = as_signal(original, "original")
    edited = edit.apply(x)
    rows = np.ascontiguousarray(edited.T)
    fs = edit.fs
    total = damage_in_time(x, x.shape[0], edit.exponents)[0]
    kept = _damage_kept(rows, edit.exponents, total)
    extremes = np.isclose(edited.max(axis=0), x.max(axis=0), rtol=0, atol=0) & np.isclose(
        edited.min(axis=0), x.min(axis=0), rtol=0, atol=0
    )
    nperseg = min(1 << int(math.log2(max(fs * 2, 16))), edited.shape[0] // 4)
    f, p0 = welch(x, fs, nperseg)
    _, p1 = welch(edited, fs, nperseg)
    lo, hi = band if band is not None else (0.0, fs / 2)
    level, shape = _asd_change(f, p0, p1, max(lo, f[1]), hi)
    return {
        "shortened": edit.shortened,
        "seconds": (edit.samples / fs, edit.length / fs),
        "joins": len(edit.joins),
        "damage_kept": kept,
        "extremes_kept": extremes,
        "asd_level_db": level,
        "asd_shape_db": shape,
        "joins_within": all(_envelope_ok(edit, rows)),
    }


def _asd_change(
    f: np.ndarray, p0: np.ndarray, p1: np.ndarray, lo: float, hi: float
) -> tuple[np.ndarray, np.ndarray]:
    """Per channel: the in-band mean change of the PSD (dB) and the largest change of its
    shape beyond that, over 1/6-octave bands (bands with under 1e-6 of the channel's
    in-band peak power left out)."""
    edges = lo * 2.0 ** (np.arange(0, 6 * math.log2(hi / lo) + 1) / 6)
    level, shape = [], []
    for c in range(p0.shape[1]):
        a, b = [], []
        for e0, e1 in zip(edges, edges[1:], strict=False):
            sel = (f >= e0) & (f < e1)
            if sel.any():
                a.append(p0[sel, c].mean())
                b.append(p1[sel, c].mean())
        a_, b_ = np.array(a), np.array(b)
        live = a_ > 1e-6 * a_.max() if a_.size and a_.max() > 0 else np.zeros(a_.size, bool)
        if not live.any():
            level.append(0.0)
            shape.append(0.0)
            continue
        db = 10 * np.log10(b_[live] / a_[live])
        mean = 10 * np.log10(b_[live].sum() / a_[live].sum())
        level.append(float(mean))
        shape.append(float(np.abs(db - mean).max()))
    return np.array(level), np.array(shape)
