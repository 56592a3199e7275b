"""Actuator limits, checked before any drive reaches a rig, and response limits, checked on
every measurement."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from . import _core
from ._arrays import as_signal, positive_float
from .exceptions import DriveLimitError, ParameterError, ShapeError

__all__ = [
    "CLIP_PASSES",
    "DriveLimits",
    "ResponseLimits",
    "ResponseViolation",
    "Violation",
    "intersect",
    "within_slices",
]


@dataclass(frozen=True)
class Violation:
    """One way a drive breaks a limit.

    Attributes
    ----------
    channel : int
    kind : {"min", "max", "rate", "rms"}
    limit, value : float
        The limit and the worst value found, in the channel's unit (per second for rate).
    sample : int or None
        Where the worst value is (None for RMS).
    """

    channel: int
    kind: str
    limit: float
    value: float
    sample: int | None

    def __str__(self) -> str:
        where = "" if self.sample is None else f" at sample {self.sample}"
        return (
            f"channel {self.channel}: {self.kind} {self.value:.6g} beyond {self.limit:.6g}{where}"
        )


def _per_channel(value: object, name: str) -> np.ndarray | None:
    if value is None:
        return None
    try:
        arr = np.atleast_1d(np.asarray(value, dtype=float))
    except (TypeError, ValueError):
        raise ParameterError(
            f"{name} must be a number or one number per channel, got {value!r}"
        ) from None
    if arr.ndim != 1:
        raise ShapeError(f"{name} must be a scalar or one value per channel")
    if np.isnan(arr).any():
        raise ParameterError(f"{name} holds NaN")
    return arr


@dataclass(frozen=True)
class DriveLimits:
    """Per-channel actuator limits.

    Each is a scalar (every channel) or one value per channel; ``None`` means unlimited.

    Parameters
    ----------
    min, max : float or array_like, optional
        Amplitude bounds in the drive's unit.
    max_rate : float or array_like, optional
        Largest ``|u[k+1] - u[k]| · fs``, unit per second.
    max_rms : float or array_like, optional
        Largest RMS over the record.
    """

    min: object = None
    max: object = None
    max_rate: object = None
    max_rms: object = None
    _arrays: dict = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        arrays = {
            k: _per_channel(getattr(self, k), k) for k in ("min", "max", "max_rate", "max_rms")
        }
        lo, hi = arrays["min"], arrays["max"]
        if lo is not None and hi is not None and np.any(np.broadcast_arrays(lo, hi)[0] > hi):
            raise ParameterError("min exceeds max on some channel")
        for k in ("max_rate", "max_rms"):
            arr = arrays[k]
            if arr is not None and np.any(arr <= 0):
                raise ParameterError(f"{k} must be positive")
        object.__setattr__(self, "_arrays", arrays)

    def check_channels(self, channels: int) -> None:
        """Raise :class:`~dfid.exceptions.ShapeError` unless every list holds one value or
        one per channel of a ``channels``-input drive.

        Parameters
        ----------
        channels : int
        """
        for name in self._arrays:
            self._limit(name, channels)

    def local(self) -> DriveLimits:
        """These limits but the RMS: the ones a stretch of a drive keeps on its own (a
        join, a time slice), which an RMS over a stretch says nothing of."""
        return DriveLimits(min=self.min, max=self.max, max_rate=self.max_rate)

    def _limit(self, name: str, channels: int) -> np.ndarray | None:
        arr = self._arrays[name]
        if arr is None:
            return None
        if arr.size not in (1, channels):
            raise ShapeError(f"{name} has {arr.size} values but the drive has {channels} channels")
        return np.broadcast_to(arr, (channels,))

    def violations(self, drive: object, fs: float) -> list[Violation]:
        """Every limit ``drive`` breaks, worst value per channel and kind.

        Parameters
        ----------
        drive : array_like, shape (samples, channels)
        fs : float
            Hz, for the rate limit.
        """
        u = as_signal(drive, "drive")
        fs = positive_float(fs, "fs")  # a rate limit means nothing at 0 Hz
        c = u.shape[1]
        found = []
        lo, hi = self._limit("min", c), self._limit("max", c)
        rate, rms = self._limit("max_rate", c), self._limit("max_rms", c)
        for ch in range(c):
            x = u[:, ch]
            if lo is not None and x.min() < lo[ch]:
                i = int(x.argmin())
                found.append(Violation(ch, "min", float(lo[ch]), float(x[i]), i))
            if hi is not None and x.max() > hi[ch]:
                i = int(x.argmax())
                found.append(Violation(ch, "max", float(hi[ch]), float(x[i]), i))
            if rate is not None and x.size > 1:
                r = np.abs(np.diff(x)) * fs
                if r.max() > rate[ch]:
                    i = int(r.argmax())
                    found.append(Violation(ch, "rate", float(rate[ch]), float(r[i]), i))
            if rms is not None:
                value = float(np.sqrt(np.mean(x**2)))
                if value > rms[ch]:
                    found.append(Violation(ch, "rms", float(rms[ch]), value, None))
        return found

    def check(self, drive: object, fs: float) -> None:
        """Raise :class:`~dfid.exceptions.DriveLimitError` if ``drive`` breaks any limit.

        Parameters
        ----------
        drive : array_like, shape (samples, channels)
        fs : float
        """
        found = self.violations(drive, fs)
        if found:
            raise DriveLimitError(
                "the drive exceeds the actuator limits and was not played: "
                + "; ".join(str(v) for v in found)
            )

    def sine_amplitude(self, channels: int, f_max: float, *, margin: float = 0.9) -> np.ndarray:
        """The largest zero-mean sine (or chirp up to ``f_max`` Hz) each channel can play,
        ``(channels,)``: ``margin`` times the least of ``max``, ``-min``, ``max_rate / (2π
        f_max)`` and ``√2 max_rms`` (inf for a channel with no limit).

        Parameters
        ----------
        channels : int
        f_max : float
            Hz, the highest frequency the signal reaches.
        margin : float
            In (0, 1].
        """
        f_max = positive_float(f_max, "f_max")
        bounds = [np.full(channels, np.inf)]
        lo, hi = self._limit("min", channels), self._limit("max", channels)
        rate, rms = self._limit("max_rate", channels), self._limit("max_rms", channels)
        if hi is not None:
            bounds.append(np.asarray(hi, float))
        if lo is not None:
            bounds.append(-np.asarray(lo, float))
        if rate is not None:
            bounds.append(np.asarray(rate, float) / (2 * np.pi * f_max))
        if rms is not None:
            bounds.append(np.sqrt(2.0) * np.asarray(rms, float))
        return margin * np.maximum(np.min(bounds, axis=0), 0.0)

    def clip(self, drive: object, fs: float) -> np.ndarray:
        """The nearest drive within the limits.

        Per channel, the least-squares nearest drive within the amplitude and rate limits
        (an exact projection: a stretch that breaks one is replaced by the nearest one that
        does not, the change shared out on both sides as far as it must reach, and the
        samples beyond are kept as they are), then scaled down to the RMS limit if it is
        over it.

        Parameters
        ----------
        drive : array_like, shape (samples, channels)
        fs : float
            Hz, for the rate limit.

        Returns
        -------
        ndarray, shape (samples, channels)
        """
        u = as_signal(drive, "drive")
        fs = positive_float(fs, "fs")
        c = u.shape[1]
        lo, hi = self._limit("min", c), self._limit("max", c)
        rate, rms = self._limit("max_rate", c), self._limit("max_rms", c)
        if lo is not None or hi is not None or rate is not None:
            # A hair inside the rate, so that the clipped steps, rounded, still pass check().
            steps = np.inf if rate is None else np.asarray(rate, float) / fs * (1 - 1e-9)
            u = _core.nearest_within(
                np.ascontiguousarray(u),
                *(
                    np.ascontiguousarray(np.broadcast_to(np.asarray(b, float), (c,)))
                    for b in (-np.inf if lo is None else lo, np.inf if hi is None else hi, steps)
                ),
            )
        else:
            u = u.copy()
        if rms is not None:
            now = np.sqrt(np.mean(u**2, axis=0))
            # A hair inside too: scaled to the limit exactly, the RMS can round above it.
            inside = np.asarray(rms, float) * (1 - 1e-9)
            scale = np.where(now > rms, inside / np.where(now > 0, now, 1.0), 1.0)
            u = u * scale
        return u


def intersect(*sets: DriveLimits | None, channels: int) -> DriveLimits | None:
    """The one set of limits a drive must keep to keep every one of ``sets``: per channel
    the highest ``min``, the lowest ``max``, ``max_rate`` and ``max_rms``.

    The rig's own limits, a campaign's ``[limits]`` and a call's ``limits=`` are joined
    with it, so that whichever is tighter on a channel holds there.

    Parameters
    ----------
    *sets : DriveLimits or None
        None (no limits) is left out.
    channels : int
        The drive's channel count; every list must hold one value or one per channel.

    Returns
    -------
    DriveLimits or None
        None when every set is None; the set itself when only one is given.

    Raises
    ------
    ShapeError
        A list has another length.
    ParameterError
        The sets leave no room on a channel (one's ``max`` below another's ``min``).
    """
    given = [s for s in sets if s is not None]
    for s in given:
        if not isinstance(s, DriveLimits):
            raise ParameterError(f"limits must be dfid.DriveLimits, got {type(s).__name__}")
        s.check_channels(channels)
    if len(given) <= 1:
        return given[0] if given else None
    joined: dict[str, object] = {}
    for name, pick in (("min", np.max), ("max", np.min), ("max_rate", np.min), ("max_rms", np.min)):
        arrays = [a for a in (s._limit(name, channels) for s in given) if a is not None]
        joined[name] = None if not arrays else pick(np.vstack(arrays), axis=0)
    lo, hi = joined["min"], joined["max"]
    if lo is not None and hi is not None:
        empty = np.flatnonzero(np.asarray(lo) > np.asarray(hi))
        if empty.size:
            ch = int(empty[0])
            raise ParameterError(
                f"the limits leave no room on channel {ch}: one set's min "
                f"{float(np.asarray(lo)[ch]):.6g} is above another's max "
                f"{float(np.asarray(hi)[ch]):.6g}"
            )
    return DriveLimits(**joined)


#: Alternations of the clip with the drive outside the slices, at most, before
#: :func:`within_slices` shortens each slice's change instead.
CLIP_PASSES = 20


def within_slices(
    drive: np.ndarray, base: np.ndarray, mask: np.ndarray, limits: DriveLimits, fs: float
) -> np.ndarray:
    """``drive`` brought within ``limits``, its samples outside ``mask`` those of ``base``
    (the drive outside the time slices left as it was).

    The clip shares a change out on both sides of where it acts, past a slice's edge too.
    The clip and the drive outside are alternated (projections onto two convex sets) up to
    :data:`CLIP_PASSES` times. Where a step at a slice's edge still breaks a limit, that
    slice's change from ``base`` is shortened, by bisection, until the slice keeps the
    stroke and rate limits; the other slices keep theirs. An RMS limit, which every slice
    shares, shortens all of them together last.

    Parameters
    ----------
    drive : ndarray, shape (samples, channels)
        The drive proposed (or already clipped).
    base : ndarray, shape (samples, channels)
        A drive within ``limits`` (the one played last): the result's samples outside the
        mask.
    mask : ndarray of bool, shape (samples,)
        The samples that may change (the time slices).
    limits : DriveLimits
    fs : float
        Hz.

    Returns
    -------
    ndarray, shape (samples, channels)
    """
    keep = mask[:, None]
    u = drive
    for _ in range(CLIP_PASSES):
        u = np.where(keep, u, base)
        if not limits.violations(u, fs):
            return u
        u = limits.clip(u, fs)
    u = np.where(keep, u, base)
    local = limits.local()
    edges = np.flatnonzero(np.diff(np.r_[False, mask, False]))
    for a, b in zip(edges[::2], edges[1::2], strict=True):
        lo_i, hi_i = max(a - 1, 0), min(b + 1, len(u))  # the steps into and out of the slice
        if not local.violations(u[lo_i:hi_i], fs):
            continue
        u[a:b] = base[a:b] + _longest(local, base[lo_i:hi_i], u[lo_i:hi_i], fs) * (
            u[a:b] - base[a:b]
        )
    if limits.violations(u, fs):
        u = base + _longest(limits, base, u, fs) * (u - base)
    return u


def _longest(limits: DriveLimits, base: np.ndarray, drive: np.ndarray, fs: float) -> float:
    """The largest share (to 2⁻⁴⁰) of the change from ``base`` (within ``limits``) to
    ``drive`` that keeps ``limits``."""
    lo, hi = 0.0, 1.0
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        if limits.violations(base + mid * (drive - base), fs):
            hi = mid
        else:
            lo = mid
    return lo


@dataclass(frozen=True)
class ResponseViolation:
    """A measured response over a warning or abort level.

    Attributes
    ----------
    channel : int
    kind : {"peak", "rms"}
    level : {"warning", "abort"}
    limit, value : float
        The level and the worst value found, in the channel's unit.
    sample : int or None
        Where the peak is (None for RMS).
    """

    channel: int
    kind: str
    level: str
    limit: float
    value: float
    sample: int | None

    def __str__(self) -> str:
        where = "" if self.sample is None else f" at sample {self.sample}"
        return (
            f"channel {self.channel}: {self.kind} {self.value:.6g} over the {self.level} "
            f"level {self.limit:.6g}{where}"
        )


@dataclass(frozen=True)
class ResponseLimits:
    """Per-channel levels a measured response must stay under, to protect the specimen.

    Each is a scalar (every channel) or one value per channel, in the response's unit;
    ``None`` means unwatched. A run over a warning level is recorded and reported; a run
    over an abort level stops the campaign (:func:`dfid.replicate` status 4, a session's
    status *aborted*) and is treated as rejected: a resumed campaign goes on from the best
    run before it with a smaller step, never replaying the aborting drive as it was.

    Parameters
    ----------
    warn_peak, abort_peak : float or array_like, optional
        Largest ``|y|``.
    warn_rms, abort_rms : float or array_like, optional
        Largest RMS over the record.
    """

    warn_peak: object = None
    abort_peak: object = None
    warn_rms: object = None
    abort_rms: object = None
    _arrays: dict = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        names = ("warn_peak", "abort_peak", "warn_rms", "abort_rms")
        arrays = {k: _per_channel(getattr(self, k), k) for k in names}
        for k, arr in arrays.items():
            if arr is not None and np.any(arr <= 0):
                raise ParameterError(f"{k} must be positive")
        if all(a is None for a in arrays.values()):
            raise ParameterError("ResponseLimits needs at least one level")
        for kind in ("peak", "rms"):
            warn, abort = arrays[f"warn_{kind}"], arrays[f"abort_{kind}"]
            if warn is not None and abort is not None:
                if np.any(np.broadcast_arrays(warn, abort)[0] > abort):
                    raise ParameterError(f"warn_{kind} exceeds abort_{kind} on some channel")
        object.__setattr__(self, "_arrays", arrays)

    def check_channels(self, channels: int) -> None:
        """Raise :class:`~dfid.exceptions.ShapeError` unless every level holds one value or
        one per channel of a ``channels``-output response: checked before a rig moves.

        Parameters
        ----------
        channels : int
        """
        for name, arr in self._arrays.items():
            if arr is not None and arr.size not in (1, channels):
                raise ShapeError(
                    f"{name} has {arr.size} values but the response has {channels} channels"
                )

    def violations(self, response: object) -> list[ResponseViolation]:
        """Every level ``response`` exceeds, worst value per channel, kind and level.

        Parameters
        ----------
        response : array_like, shape (samples, channels)
        """
        y = as_signal(response, "response")
        c = y.shape[1]
        self.check_channels(c)
        found = []
        peak_at = np.abs(y).argmax(axis=0)
        peaks = np.abs(y[peak_at, np.arange(c)])
        rms = np.sqrt(np.mean(y**2, axis=0))
        for level in ("warning", "abort"):
            prefix = "warn" if level == "warning" else "abort"
            for kind, values in (("peak", peaks), ("rms", rms)):
                arr = self._arrays[f"{prefix}_{kind}"]
                if arr is None:
                    continue
                limit = np.broadcast_to(arr, (c,))
                for ch in np.flatnonzero(values > limit):
                    sample = int(peak_at[ch]) if kind == "peak" else None
                    found.append(
                        ResponseViolation(
                            int(ch), kind, level, float(limit[ch]), float(values[ch]), sample
                        )
                    )
        return found
