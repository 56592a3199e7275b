"""Figures of a campaign's runs: the NEE per run, time histories, the worst error's events,
and the drive against its limits."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from .base import _figure, _legend, _marks, _names, _thinned, _whole_runs

__all__ = [
    "nee_history",
    "time_histories",
    "comparison",
    "run_history",
    "max_error",
    "channels",
    "error_events",
    "drive_limits",
]


def nee_history(
    curves: Mapping[str, np.ndarray],
    *,
    title: str = "NEE per pass",
    xlabel: str = "pass",
    start: int = 1,
):
    """NEE in dB against pass (or run) number.

    Parameters
    ----------
    curves : mapping of str to array_like, shape (passes,)
        One labelled line each, in dB.
    title, xlabel : str
    start : int
        Number of the first point (1 for passes, 0 for rig runs from the zero drive).
    """
    fig, axes = _figure()
    ax = axes[0, 0]
    for label, curve in curves.items():
        curve = np.asarray(curve, float)
        ax.plot(np.arange(start, start + curve.size), curve, marker="o", markersize=2, label=label)
    ax.set_xlabel(xlabel)
    ax.set_ylabel("NEE (dB)")
    fig.suptitle(title)
    ax.grid(True, alpha=0.3)
    _whole_runs(ax)
    _legend(ax)
    return fig


def time_histories(
    fs: float,
    target: np.ndarray,
    responses: Mapping[str, np.ndarray],
    *,
    unit: str = "",
    title: str = "",
):
    """Target and responses against time (top) and each response's error (bottom).

    Parameters
    ----------
    fs : float
        Hz.
    target : ndarray, shape (samples,)
        One channel.
    responses : mapping of str to ndarray, shape (samples,)
    unit : str
    title : str
    """
    fig, axes = _figure(2, 1, size=(9.0, 5.5))
    top, bottom = axes[0, 0], axes[1, 0]
    top.plot(*_thinned(fs, target), "k", linewidth=1.2, label="target")
    for label, y in responses.items():
        top.plot(*_thinned(fs, y), linewidth=0.8, label=label)
        bottom.plot(*_thinned(fs, target - y), linewidth=0.8, label=label)
    top.set_ylabel(f"response ({unit})" if unit else "response")
    bottom.set_ylabel(f"error ({unit})" if unit else "error")
    bottom.set_xlabel("time (s)")
    fig.suptitle(title)
    for ax in (top, bottom):
        ax.grid(True, alpha=0.3)
    _legend(top)
    return fig


def comparison(
    fs: float,
    target: np.ndarray,
    runs: Mapping[str, tuple[np.ndarray, np.ndarray]],
    *,
    unit: str = "",
    title: str = "",
):
    """Methods side by side: NEE per rig run (top), then each method's final error in its
    own panel, so that no trace hides under another.

    Parameters
    ----------
    fs : float
        Hz.
    target : ndarray, shape (samples,)
        One channel.
    runs : mapping of str to (ndarray, ndarray)
        Per method: its NEE per run (dB, from run 0) and its final response ``(samples,)``.
    unit : str
    title : str
    """
    fig, axes = _figure(1 + len(runs), 1, size=(9.0, 2.4 * (1 + len(runs)) + 0.8))
    top = axes[0, 0]
    peak = max(float(np.max(np.abs(target - y))) for _, y in runs.values())
    for k, (label, (curve, y)) in enumerate(runs.items()):
        color = f"C{k}"
        curve = np.asarray(curve, float)
        top.plot(np.arange(curve.size), curve, marker="o", markersize=3, color=color, label=label)
        ax = axes[k + 1, 0]
        ax.plot(*_thinned(fs, target - y), color=color, linewidth=0.7)
        ax.set_ylim(-1.05 * peak, 1.05 * peak)
        ax.set_ylabel(f"error ({unit})" if unit else "error")
        ax.set_title(
            f"{label}, run {curve.size - 1}: NEE {curve[-1]:.1f} dB", loc="right", fontsize="medium"
        )
        ax.grid(True, alpha=0.3)
    top.set_xlabel("rig run")
    top.set_ylabel("NEE (dB)")
    top.grid(True, alpha=0.3)
    _whole_runs(top)
    _legend(top)
    axes[-1, 0].set_xlabel("time (s)")
    fig.suptitle(title)
    return fig


def run_history(
    nee_db: np.ndarray,
    accepted: np.ndarray,
    *,
    names: Sequence[str] | None = None,
    title: str = "NEE per rig run",
):
    """NEE (dB) per rig run and output channel; runs rejected by a step relaxation marked.

    Parameters
    ----------
    nee_db : array_like, shape (runs, channels)
    accepted : array_like of bool, shape (runs,)
    names : sequence of str, optional
        Channel names.
    title : str
    """
    nee_db = np.atleast_2d(np.asarray(nee_db, float))
    accepted = np.asarray(accepted, bool)
    runs = np.arange(nee_db.shape[0])
    fig, axes = _figure()
    ax = axes[0, 0]
    for c, name in enumerate(_names(names, nee_db.shape[1], "y")):
        (line,) = ax.plot(runs[accepted], nee_db[accepted, c], marker="o", markersize=3, label=name)
        if (~accepted).any():
            ax.plot(
                runs[~accepted],
                nee_db[~accepted, c],
                "x",
                color=line.get_color(),
                markersize=7,
                label=f"{name}: rejected",
            )
    ax.set_xlabel("rig run")
    ax.set_ylabel("NEE (dB)")
    fig.suptitle(title)
    ax.grid(True, alpha=0.3)
    _whole_runs(ax)
    _legend(ax)
    return fig


def max_error(
    max_abs: np.ndarray,
    *,
    names: Sequence[str] | None = None,
    units: Sequence[str] | None = None,
):
    """Largest absolute error per rig run, one panel per output channel (log scale).

    Parameters
    ----------
    max_abs : array_like, shape (runs, channels)
    names, units : sequence of str, optional
    """
    max_abs = np.atleast_2d(np.asarray(max_abs, float))
    c = max_abs.shape[1]
    fig, axes = _figure(c, 1, size=(8.0, 2.6 * c + 0.6))
    units = list(units) if units is not None else [""] * c
    for i, name in enumerate(_names(names, c, "y")):
        ax = axes[i, 0]
        ax.semilogy(
            np.arange(max_abs.shape[0]), max_abs[:, i], marker="o", markersize=3, label=name
        )
        ax.set_ylabel(f"max |error| ({units[i]})" if units[i] else "max |error|")
        ax.set_title(name, loc="right", fontsize="medium")
        ax.grid(True, which="both", alpha=0.3)
        _whole_runs(ax)
    axes[-1, 0].set_xlabel("rig run")
    fig.suptitle("Largest error per run")
    return fig


def channels(
    fs: float,
    target: np.ndarray,
    response: np.ndarray,
    *,
    names: Sequence[str] | None = None,
    units: Sequence[str] | None = None,
    title: str = "",
):
    """The MIMO grid: per output channel, target and response (left) and the error (right).

    Parameters
    ----------
    fs : float
        Hz.
    target, response : array_like, shape (samples, channels)
    names, units : sequence of str, optional
    title : str
    """
    d = np.atleast_2d(np.asarray(target, float).T).T
    y = np.atleast_2d(np.asarray(response, float).T).T
    c = d.shape[1]
    fig, axes = _figure(c, 2, size=(12.0, 2.4 * c + 0.8))
    units = list(units) if units is not None else [""] * c
    for i, name in enumerate(_names(names, c, "y")):
        left, right = axes[i, 0], axes[i, 1]
        left.plot(*_thinned(fs, d[:, i]), "k", linewidth=1.0, label="target")
        left.plot(*_thinned(fs, y[:, i]), linewidth=0.7, label="response")
        right.plot(*_thinned(fs, d[:, i] - y[:, i]), color="tab:red", linewidth=0.7, label="error")
        unit = f" ({units[i]})" if units[i] else ""
        left.set_ylabel(name + unit)
        right.set_ylabel("error" + unit)
        for ax in (left, right):
            ax.grid(True, alpha=0.3)
        if i == 0:
            _legend(left)
            _legend(right)
    axes[-1, 0].set_xlabel("time (s)")
    axes[-1, 1].set_xlabel("time (s)")
    fig.suptitle(title)
    return fig


def error_events(
    fs: float,
    error: np.ndarray,
    *,
    name: str = "y",
    unit: str = "",
    frame: float = 1.0,
    events: int = 5,
    title: str = "",
):
    """One channel's error against time, with its worst ``events`` frames marked (the
    frames of ``frame`` s with the largest RMS error, each labelled by its RMS).

    Parameters
    ----------
    fs : float
        Hz.
    error : array_like, shape (samples,)
    name, unit : str
    frame : float
        s.
    events : int
    title : str
    """
    e = np.asarray(error, float).ravel()
    n = max(1, int(round(frame * fs)))
    frames = e.size // n
    fig, axes = _figure(size=(12.0, 3.6))
    ax = axes[0, 0]
    ax.plot(*_thinned(fs, e), color="tab:red", linewidth=0.6, label="error")
    if frames:
        rms = np.sqrt(np.mean(e[: frames * n].reshape(frames, n) ** 2, axis=1))
        worst = np.zeros(frames, bool)
        worst[np.argsort(rms)[::-1][:events]] = True
        # Adjacent worst frames are one event, labelled once with its largest frame RMS.
        edges = np.flatnonzero(np.diff(np.concatenate([[0], worst.astype(int), [0]])))
        for first, stop in zip(edges[0::2], edges[1::2], strict=True):
            ax.axvspan(first * n / fs, stop * n / fs, color="tab:orange", alpha=0.25, lw=0)
            ax.annotate(
                f"RMS {rms[first:stop].max():.3g}",
                (first * n / fs, 1.0),
                xycoords=("data", "axes fraction"),
                va="bottom",
                fontsize=8,
            )
        ax.plot([], [], color="tab:orange", alpha=0.4, lw=6, label=f"worst {frame:g} s frames")
    ax.set(xlabel="time (s)", ylabel=f"error {name}" + (f" ({unit})" if unit else ""))
    ax.grid(True, alpha=0.3)
    _legend(ax)
    fig.suptitle(title)
    return fig


def drive_limits(
    fs: float,
    drive: np.ndarray,
    limits,
    *,
    names: Sequence[str] | None = None,
    units: Sequence[str] | None = None,
    title: str = "",
):
    """Each input's drive against its stroke limits, with the samples at a limit or at the
    rate limit marked (where a clip acts).

    Parameters
    ----------
    fs : float
        Hz.
    drive : array_like, shape (samples, inputs)
    limits : DriveLimits, optional
        None: the drive alone.
    names, units : sequence of str, optional
    title : str
    """
    u = np.atleast_2d(np.asarray(drive, float).T).T
    m = u.shape[1]
    fig, grid = _figure(m, 1, size=(12.0, 2.2 * m + 0.8))
    axes = grid[:, 0]
    units = list(units) if units is not None else [""] * m
    for i, name in enumerate(_names(names, m, "u")):
        ax = axes[i]
        ax.plot(*_thinned(fs, u[:, i]), linewidth=0.7, label="drive")
        if limits is not None:
            lo, hi, rate = (
                None if (v := limits._limit(key, m)) is None else float(v[i])
                for key in ("min", "max", "max_rate")
            )
            for level in (lo, hi):
                if level is not None and np.isfinite(level):
                    ax.axhline(level, color="k", linestyle="--", linewidth=0.8)
            span = max(float(np.ptp(u[:, i])), 1e-300)
            at = np.zeros(u.shape[0], bool)
            for level in (lo, hi):
                if level is not None and np.isfinite(level):
                    at |= np.abs(u[:, i] - level) <= 1e-9 * span
            if rate is not None and np.isfinite(rate) and u.shape[0] > 1:
                fast = np.abs(np.diff(u[:, i])) * fs >= rate * (1 - 1e-9)
                at[1:] |= fast
            if at.any():
                k = _marks(at)
                ax.plot(k / fs, u[k, i], ".", color="tab:red", markersize=4, label="at a limit")
        ax.set_ylabel(name + (f" ({units[i]})" if units[i] else ""))
        ax.grid(True, alpha=0.3)
        _legend(ax)
    axes[-1].set_xlabel("time (s)")
    fig.suptitle(title)
    return fig
