"""Fatigue-sensitive editing: a multi-channel record shortened by the stretches that carry
little pseudo-damage on every channel.

The method is the one the durability literature and nCode's fatigue editing describe:

1. each channel's rainflow cycles are placed in time (:func:`dfid.metrics.damage_in_time`:
   a cycle's Basquin damage ``n S^m`` split between the windows of its two reversals), for
   every exponent ``m`` asked for;
2. the windows kept are those of the least time, the joins' own included, whose shares of
   every channel's damage at every exponent each add up to ``keep_damage``: a covering
   linear programme over the windows (HiGHS) prices each channel and exponent; at those
   prices, scaled until every share is met, the cheapest cut in which each gap costs its
   join and is long enough to hold it is exact on the chain of windows
   (:func:`dfid._core.cheapest_cut`); kept windows next to a gap are then dropped while the
   shares allow. The windows that hold each channel's global peak and valley are always
   kept, and so are the record's first and last join length (its start and end state);
3. the cut times are the same on every channel, so the channels stay in phase;
4. each join is a crossfade over ``join`` seconds from the material just after the kept
   stretch to the material just before the next (raised cosine): it is continuous with both
   sides, and its values are blends of removed, low-damage samples, so it adds no cycle
   bigger than the ones around it; by default (:data:`JOIN`) it is slow enough for the rig
   to follow, so that the joins can be iterated as far as the rest;
5. the edited record's damage is measured by rainflow again, and the linear programme's
   goal is searched (a few edits) for the least that still keeps ``keep_damage`` on every
   channel at every exponent: a cut can break a cycle whose reversals were kept apart, and a
   join pairs reversals anew.

The edit list (:class:`Edit`, JSON) holds the kept intervals in the original's samples and
each join's length, so that the same cut can be checked, or applied to another record of
the same length: the drive iterated for the original (:meth:`Edit.apply`), whose joins are
then iterated alone (:meth:`Edit.slices` for :func:`dfid.replicate`, each join ± twice the
model's length, :func:`join_margin`).
"""

from __future__ import annotations

from .cut import EXPONENTS, KEEP_DAMAGE, MARGIN_MODELS, Edit, join_margin
from .fatigue import CONTEXT, JOIN, WINDOW, EditWarning, fatigue_edit
from .summary import edit_summary

__all__ = [
    "CONTEXT",
    "EXPONENTS",
    "JOIN",
    "KEEP_DAMAGE",
    "MARGIN_MODELS",
    "WINDOW",
    "Edit",
    "EditWarning",
    "edit_summary",
    "fatigue_edit",
    "join_margin",
]
