"""What an edit kept: the damage per channel and exponent, the extremes, the spectrum's
level and shape, the joins."""

from __future__ import annotations

import math

import numpy as np

from .._arrays import as_signal
from ..metrics import damage_in_time, welch
from .cut import Edit
from .fatigue import _damage_kept, _envelope_ok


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
