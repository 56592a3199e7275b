"""The fatigue edit of a record: the least time, joins included, that keeps every channel's
damage, joined within the values around each join and within a drive's limits."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .. import _core
from .._arrays import as_signal, positive_float, warn_user
from .._lazy import lazy
from ..exceptions import ParameterError, ShapeError
from ..limits import DriveLimits
from ..metrics.errors import _rows
from ..metrics.fatigue import damage_of_rows_in_time
from .cut import EXPONENTS, KEEP_DAMAGE, Edit, _bridge

if TYPE_CHECKING:
    import scipy.optimize
else:
    scipy = lazy("scipy")

#: Seconds per damage window: the edit's resolution. With the joins priced it hardly matters
#: (``benches/python/editing.py``, 16 7-post road loads of 20 minutes, 0.8 s joins: 0.1 s
#: windows cut 49.2 / 22.4 % in the median / worst, 0.25 s 49.2 / 22.6 %, 0.5 s
#: 49.0 / 20.7 %; 0.1 s takes up to 25 s an edit); chosen with the rounding alone, where
#: 0.25 s cut the worst road most.
WINDOW = 0.25
#: Seconds of each join's crossfade: a crossfade of responses is one the rig can follow only
#: if it is slow against the specimen's dynamics. Chosen on the worst case of
#: ``benches/python/joins.py`` (6 road loads of 10 minutes, the joins iterated as often as
#: the whole road): by the LP's rounding alone the joins ended 14.2 dB above the whole
#: road's NEE in the median at 0.1 s, 1.5 dB at 0.5 s and 0.2 dB at 0.8 s (worst 31.1, 18.0,
#: 14.2 dB); priced, 0.3 dB at 0.8 s (worst 10.7). ``editing.py`` cuts 51.0, 49.6, 49.2 and
#: 49.0 % in the median at 0.1, 0.5, 0.8 and 1 s (worst 25.1, 22.9, 22.6, 22.0 %).
JOIN = 0.8
#: Seconds either side of a join whose values it must stay within (or the join's length, if
#: longer: a join made longer blends material from further into its gap).
CONTEXT = 2.0
#: The longest join, in joins: a join that still fails takes more of its gap instead.
_LONGEST = 8
#: Edits made, at most, in the search for the covering LP's goal.
_ATTEMPTS = 6
#: The least move of the covering LP's goal between two edits of its search.
_GOAL_STEP = 1e-3
#: Halvings of the search for the scale of the LP's prices.
_BISECTIONS = 16


class EditWarning(UserWarning):
    """An edit could not cut the record as asked (it keeps more than it had to)."""


def _intervals(keep: np.ndarray, window: int, samples: int, join: int) -> list[list[int]]:
    """Kept windows (the first and last among them) as sample intervals, the gaps too short
    for a join (which takes ``join`` samples from each end of its gap) filled."""
    out: list[list[int]] = []
    for w in np.flatnonzero(keep):
        a, b = int(w) * window, min((int(w) + 1) * window, samples)
        if out and a - out[-1][1] < 2 * join:
            out[-1][1] = b
        else:
            out.append([a, b])
    return out


def _envelope_ok(edit: Edit, rows: np.ndarray) -> list[bool]:
    """Per join of the edited record ``rows`` ``(channels, length)``: its values lie within
    those of the :data:`CONTEXT` seconds either side of it, or of its own length if longer
    (per channel), so that a cycle it takes part in is no bigger than the ones around it."""
    context = max(1, round(CONTEXT * edit.fs))
    ok = []
    for a, b in edit.joins_at():
        reach = max(context, b - a)
        left, right, bridge = rows[:, max(a - reach, 0) : a], rows[:, b : b + reach], rows[:, a:b]
        low = np.minimum(left.min(axis=1), right.min(axis=1))
        high = np.maximum(left.max(axis=1), right.max(axis=1))
        ok.append(bool(np.all(bridge.min(axis=1) >= low) and np.all(bridge.max(axis=1) <= high)))
    return ok


def _join_breaks(
    drive: np.ndarray, edit: Edit, limits: DriveLimits, fs: float, seen: dict
) -> list[bool]:
    """Per join: whether the edited drive breaks ``limits`` across it: over the crossfade
    and the steps into and out of it, which depend on the join's own gap and length only
    (so each is judged once, in ``seen``)."""
    out = []
    for (_, stop), join, (start, _) in zip(edit.kept, edit.joins, edit.kept[1:], strict=False):
        key = (stop, start, join)
        if key not in seen:
            piece = np.concatenate(
                [
                    drive[stop - 1 : stop],
                    _bridge(drive, stop, start, join),
                    drive[start : start + 1],
                ]
            )
            seen[key] = bool(limits.violations(piece, fs))
        out.append(seen[key])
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
    """The fatigue edit of ``signal``: a short cut (at the window's resolution, each join's
    time counted) that keeps ``keep_damage`` of every channel's pseudo-damage at every
    exponent, every channel's global peak and valley, and the record's first and last
    ``join`` seconds (see the module docstring for the method).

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
            f"the record is {n / fs:g} s, too short to edit with joins of {j / fs:g} s (it "
            f"needs {8 * j / fs:g} s): give a shorter join"
        )
    u = None if drive is None else as_signal(drive, "drive")
    if u is not None and u.shape[0] != n:
        raise ShapeError(f"the drive has {u.shape[0]} samples; the signal {n}")
    bound = limits.local() if u is not None and limits is not None else None
    rows = _rows(x)  # (channels, samples): every edit below is assembled from these
    damage = damage_of_rows_in_time(rows, w, np.asarray(ms))  # (windows, channels, exponents)
    total = damage.sum(axis=0)
    live = total > 0  # a constant channel has no damage to keep
    share = np.where(live, damage / np.where(live, total, 1.0), 0.0)
    must = np.zeros(share.shape[0], bool)
    must[np.concatenate([x.argmax(axis=0), x.argmin(axis=0)]) // w] = True
    must[: -(-j // w)] = must[(n - j) // w :] = True  # the record's ends
    gap = -(-2 * j // w)  # windows a gap needs to hold both ends of its join
    # The LP's goal is searched for the least that still measures keep_damage: a cut breaks
    # some cycles (below the goal) and the joins pair others anew (above it).
    best: Edit | None = None
    low, high, goal = 0.0, 1.0, keep
    for _ in range(_ATTEMPTS):
        chosen = _select(share[:, live], must, goal, gap, j / w)
        edit, edited = _joined(rows, u, bound, fs, chosen, w, j, n, ms, keep)
        kept = float(_damage_kept(edited, ms, total).min())
        if kept >= keep:
            if best is None or edit.length < best.length:
                best = edit
            high, nxt = goal, goal - (kept - keep) - _GOAL_STEP
        else:
            if goal >= 1.0:
                break
            low, nxt = goal, goal + (keep - kept) + _GOAL_STEP
        # The damage kept moves with the goal nearly one for one: step by the miss, but
        # bisect once the step would leave the bracket.
        goal = nxt if low < nxt < high else 0.5 * (low + high)
        if high - low < _GOAL_STEP:
            break
    if best is not None and best.joins:
        return best
    warn_user(
        f"the edit could not keep {keep:.0%} of every channel's damage by cutting: the "
        "record is kept whole",
        EditWarning,
    )
    return Edit(fs, n, ((0, n),), (), ms, keep, w)


def _select(share: np.ndarray, must: np.ndarray, goal: float, gap: int, join: float) -> np.ndarray:
    """The windows to keep: the least time, joins included, whose shares ``(windows,
    constraints)`` each sum to ``goal``, ``must`` among them.

    The covering LP ``min Σ x`` s.t. ``shareᵀ x ≥ goal``, ``0 ≤ x ≤ 1`` (``x = 1`` on
    ``must``) prices each constraint (its dual). At those prices, scaled, each window is
    worth its weighted share, and the cheapest cut whose every gap costs ``join`` windows and
    is at least ``gap`` windows long (:func:`dfid._core.cheapest_cut`, exact on the chain) is
    searched for the least scale that meets every constraint, then trimmed
    (:func:`_trimmed`). The LP's own rounding (every window with ``x > 0``) is kept instead
    when it costs less."""
    if share.shape[1] == 0:
        return must.copy()
    result = scipy.optimize.linprog(
        np.ones(share.shape[0]),
        A_ub=-share.T,
        b_ub=np.full(share.shape[1], -goal),
        bounds=np.column_stack([must.astype(float), np.ones(share.shape[0])]),
        method="highs",
    )
    if result.status != 0:  # only a goal above what the windows hold: keep them all
        return np.ones(share.shape[0], bool)
    rounded = (result.x > 1e-9) | must
    prices = np.maximum(-result.ineqlin.marginals, 0.0)
    # Every constraint priced a little, so that a scale high enough keeps what each needs.
    prices += 1e-6 * max(float(prices.sum()), 1.0) / prices.size
    worth = share @ prices

    def cut(scale: float) -> np.ndarray:
        return _core.cheapest_cut(1.0 - scale * worth, must, gap, join)

    def meets(keep: np.ndarray) -> bool:
        return bool(np.all(share[keep].sum(axis=0) >= goal - 1e-12))

    low, high = 0.0, 1.0
    best = cut(high)
    while not meets(best):
        low, high = high, 2.0 * high
        if high > 1e12:
            return rounded
        best = cut(high)
    for _ in range(_BISECTIONS):
        scale = 0.5 * (low + high)
        keep = cut(scale)
        if meets(keep):
            high, best = scale, keep
        else:
            low = scale
    return min((_trimmed(best, share, must, goal), rounded), key=lambda k: _time(k, gap, join))


def _trimmed(keep: np.ndarray, share: np.ndarray, must: np.ndarray, goal: float) -> np.ndarray:
    """``keep`` with kept windows next to a gap dropped while every constraint still meets
    ``goal``, the smallest share first: the prices' cut keeps a block of equal windows whole
    or not at all. A gap only grows, or two merge, so none becomes too short."""
    keep = keep.copy()
    slack = share[keep].sum(axis=0) - goal
    while True:
        dropped = np.concatenate([[False], ~keep, [False]])
        edge = np.flatnonzero(keep & ~must & (dropped[:-2] | dropped[2:]))
        fits = edge[np.all(share[edge] <= slack + 1e-15, axis=1)]
        if fits.size == 0:
            return keep
        i = int(fits[np.argmin(share[fits].sum(axis=1))])
        keep[i] = False
        slack -= share[i]


def _time(keep: np.ndarray, gap: int, join: float) -> float:
    """Windows of the record ``keep`` leaves, a gap shorter than ``gap`` kept and each other
    costing ``join``."""
    edges = np.diff(np.concatenate([[1], keep.astype(np.int8), [1]]))
    starts, stops = np.flatnonzero(edges == -1), np.flatnonzero(edges == 1)
    runs = stops - starts
    return float(keep.size - runs[runs >= gap].sum() + join * np.count_nonzero(runs >= gap))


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
    """The edit of the windows ``chosen``, and the edited ``rows``. A join over which the
    drive would break the limits is made twice as long (up to :data:`_LONGEST` times
    ``join``: a slower fade is a slower drive); one that would leave its neighbours' values,
    or is as long as that and still breaks them, has the stretches either side of it keep
    more of its gap (one window, then two, four...), and the gap is kept whole only once too
    little of it is left for the join."""

    def make(intervals: list[list[int]], joins: list[int]) -> Edit:
        kept = tuple((a, b) for a, b in intervals)
        return Edit(fs, samples, kept, tuple(joins), exponents, keep, window)

    intervals = _intervals(chosen, window, samples, join)
    joins = [join] * (len(intervals) - 1)
    grown = [0] * len(joins)  # how often each join's stretches took more of its gap
    judged: dict = {}
    while True:  # ends: every failed join lengthens, or its gap shrinks by 2 windows or more
        edit = make(intervals, joins)
        edited = edit._assemble(rows, 1)
        outside = [not ok for ok in _envelope_ok(edit, edited)]
        breaks = [False] * len(outside)
        if bound is not None and u is not None:
            breaks = _join_breaks(u, edit, bound, fs, judged)
        if not any(outside) and not any(breaks):
            return edit, edited
        merged: list[list[int]] = [list(intervals[0])]
        lengths: list[int] = []
        grows: list[int] = []
        for i, (out, broke) in enumerate(zip(outside, breaks, strict=True)):
            nxt = list(intervals[i + 1])
            length, g = joins[i], grown[i]
            if broke and 2 * length <= _LONGEST * join:
                length *= 2
            elif out or broke:
                merged[-1][1] += window << g
                nxt[0] -= window << g
                g += 1
            if nxt[0] - merged[-1][1] < 2 * length:
                merged[-1][1] = nxt[1]  # no join will do: the gap stays
            else:
                merged.append(nxt)
                lengths.append(length)
                grows.append(g)
        intervals, joins, grown = merged, lengths, grows


def _damage_kept(edited: np.ndarray, exponents: tuple[float, ...], total: np.ndarray) -> np.ndarray:
    """The damage of the edited record ``edited`` ``(channels, length)`` over the
    original's, ``(channels, exponents)``; 1 for a channel with none."""
    now = damage_of_rows_in_time(edited, edited.shape[1], np.asarray(exponents))[0]
    return np.where(total > 0, now / np.where(total > 0, total, 1.0), 1.0)
