"""Spectral figures: PSD overlays of target and response, and a cascade of run spectra."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .base import _figure, _legend, _low_content, _names

__all__ = ["psd", "cascade"]


def psd(
    fs: float,
    target: np.ndarray,
    response: np.ndarray,
    drive: np.ndarray | None = None,
    *,
    names: Sequence[str] | None = None,
    units: Sequence[str] | None = None,
    drive_names: Sequence[str] | None = None,
    drive_units: Sequence[str] | None = None,
    band: tuple[float, float] | None = None,
    nperseg: int | None = None,
):
    """Welch PSDs: target, response and error per output channel, and the drive's PSD.

    Parameters
    ----------
    fs : float
        Hz.
    target, response : array_like, shape (samples, channels)
    drive : array_like, shape (samples, inputs), optional
    names, units : sequence of str, optional
        Output channels.
    drive_names, drive_units : sequence of str, optional
    band : (float, float), optional
        Frequency axis limits (Hz).
    nperseg : int, optional
        Welch segment (default ``fs / 10`` rounded to a power of two).
    """
    d = np.atleast_2d(np.asarray(target, float).T).T
    y = np.atleast_2d(np.asarray(response, float).T).T
    c = d.shape[1]
    drive_rows = 0
    if drive is not None:
        drive_rows = len(set(drive_units)) if drive_units is not None else 1
    rows = c + drive_rows
    fig, axes = _figure(rows, 1, size=(8.0, 2.6 * rows + 0.6))
    from ..metrics import default_nperseg
    from ..metrics import welch as psd

    log = _low_content(fs, d)
    if nperseg is None:
        # Low content on a log axis needs fine lines: 16x the default segment.
        nperseg = default_nperseg(fs) * (16 if log else 1)
    nperseg = min(nperseg, d.shape[0] if not log else max(d.shape[0] // 4, 1))
    units = list(units) if units is not None else [""] * c

    def welch(x):
        return psd(np.atleast_2d(np.asarray(x, float).T).T, fs, nperseg)

    f, sd = welch(d)
    _, sy = welch(y)
    _, se = welch(d - y)
    for i, name in enumerate(_names(names, c, "y")):
        ax = axes[i, 0]
        ax.semilogy(f, sd[:, i], "k", linewidth=1.0, label="target")
        ax.semilogy(f, sy[:, i], linewidth=0.8, label="response")
        ax.semilogy(f, se[:, i], color="tab:red", linewidth=0.8, label="error")
        ax.set_ylabel(f"PSD ({units[i]}²/Hz)" if units[i] else "PSD (1/Hz)")
        ax.set_title(name, loc="right", fontsize="medium")
    if drive is not None:
        u = np.atleast_2d(np.asarray(drive, float).T).T
        _, su = welch(u)
        dunits = list(drive_units) if drive_units is not None else [""] * u.shape[1]
        dnames = _names(drive_names, u.shape[1], "u")
        for row, unit in enumerate(dict.fromkeys(dunits)):
            ax = axes[c + row, 0]
            for j in (j for j in range(u.shape[1]) if dunits[j] == unit):
                ax.semilogy(f, su[:, j], linewidth=0.8, label=dnames[j])
            ax.set_ylabel(f"PSD ({unit}²/Hz)" if unit else "PSD (1/Hz)")
            ax.set_title(f"drive ({unit})" if unit else "drive", loc="right", fontsize="medium")
            _legend(ax)
    for ax in axes[:, 0]:
        ax.grid(True, which="both", alpha=0.3)
        if log:
            ax.set_xscale("log")
            ax.set_xlim(f[1], f[-1] if band is None else band[1])
        if band is not None:
            ax.set_xlim(max(band[0], f[1]) if log else band[0], band[1])
    _legend(axes[0, 0])
    axes[-1, 0].set_xlabel("frequency (Hz)")
    return fig


def cascade(values: np.ndarray, fs: float, *, delay: int | None = None):
    """The model x inverse cascade, one panel per (output, target) pair (Figs 3.10, 6.5).

    A perfect delayed inverse is a unit impulse at the delay on the diagonal and zero
    elsewhere.

    Parameters
    ----------
    values : array_like, shape (n_outputs, n_outputs, taps)
        :func:`dfid.inverse.cascade`'s result.
    fs : float
        Hz.
    delay : int, optional
        The inverse's delay Δ in samples, marked on every panel.
    """
    values = np.asarray(values, float)
    n = values.shape[0]
    fig, axes = _figure(n, n, size=(4.0 * n + 2.0, 2.8 * n + 0.8))
    t = np.arange(values.shape[2]) / fs
    for i in range(n):
        for j in range(n):
            ax = axes[i, j]
            ax.plot(t, values[i, j], linewidth=0.8, label=f"({i}, {j})")
            if delay is not None:
                ax.axvline(delay / fs, color="r", linestyle="--", linewidth=0.8, label="Δ")
            ax.set_xlabel("time (s)")
            ax.set_ylabel("cascade")
            ax.grid(True, alpha=0.3)
            ax.legend(fontsize="small")
    return fig
