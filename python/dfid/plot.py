"""Figures, drawn with matplotlib's object API on a headless backend (the ``plot`` extra).

Each function takes the data it shows and returns a ``matplotlib.figure.Figure``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from .exceptions import DfidError
from .ident import FirModel, Frf

__all__ = [
    "available",
    "cascade",
    "channels",
    "frf",
    "impulse_response",
    "max_error",
    "nee_history",
    "psd",
    "run_history",
    "time_histories",
]


def available() -> bool:
    """Whether matplotlib can be imported."""
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        return False
    return True


def _figure(rows: int = 1, cols: int = 1, *, size: tuple[float, float] = (8.0, 4.5)):
    try:
        from matplotlib.figure import Figure
    except ImportError:
        raise DfidError("plots need matplotlib: pip install 'dfid[plot]'") from None
    fig = Figure(figsize=size, layout="constrained")
    axes = fig.subplots(rows, cols, squeeze=False)
    return fig, axes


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
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    ax.legend()
    return fig


def frf(
    models: Mapping[str, FirModel],
    measured: Frf | None = None,
    *,
    fmax: float | None = None,
    output_names: Sequence[str] | None = None,
    input_names: Sequence[str] | None = None,
    output_units: Sequence[str] | None = None,
    input_units: Sequence[str] | None = None,
):
    """Magnitude and phase of each model's FRF per path, with an H1 estimate and its
    coherence when given.

    Parameters
    ----------
    models : mapping of str to FirModel
    measured : Frf, optional
    fmax : float, optional
        Upper frequency in Hz (default Nyquist).
    output_names, input_names : sequence of str, optional
    output_units, input_units : sequence of str, optional
        For the magnitude axis label (output unit per input unit).
    """
    first = next(iter(models.values()))
    n, m = first.n_outputs, first.n_inputs
    fmax = first.fs / 2 if fmax is None else fmax
    # Log-spaced from a tenth of the first H1 line (or fs / 10^4) up to fmax.
    fmin = fmax / 1e3 if measured is None else max(measured.freqs[1] / 2, fmax / 1e4)
    freqs = np.geomspace(fmin, fmax, 800)
    rows = 3 if measured is not None else 2
    fig, axes = _figure(rows * n, m, size=(5.0 * m + 3.0, 2.6 * rows * n))
    out = output_names or [f"y{i}" for i in range(n)]
    inp = input_names or [f"u{j}" for j in range(m)]
    if measured is not None:
        keep = (measured.freqs > 0) & (measured.freqs <= fmax)
    for label, model in models.items():
        H = model.frf(freqs)
        for i in range(n):
            for j in range(m):
                axes[rows * i, j].loglog(freqs, np.abs(H[:, i, j]), label=label)
                axes[rows * i + 1, j].semilogx(freqs, np.degrees(np.angle(H[:, i, j])), label=label)
    for i in range(n):
        for j in range(m):
            mag, ph = axes[rows * i, j], axes[rows * i + 1, j]
            if measured is not None:
                f = measured.freqs[keep]
                mag.loglog(f, np.abs(measured.H[keep, i, j]), "k:", label="H1")
                ph.semilogx(f, np.degrees(np.angle(measured.H[keep, i, j])), "k:", label="H1")
                coh = axes[rows * i + 2, j]
                coh.semilogx(f, measured.coherence[keep, i], "k")
                coh.axhline(0.75, color="r", linewidth=0.8, linestyle="--")
                coh.set_ylim(0, 1.05)
                coh.set_ylabel("coherence")
                coh.set_xlabel("frequency (Hz)")
            mag.set_title(f"{out[i]} / {inp[j]}")
            unit = ""
            if output_units and input_units:
                unit = f" ({output_units[i]}/{input_units[j]})"
            mag.set_ylabel("|H|" + unit)
            for ax in axes[rows * i : rows * (i + 1), j]:
                ax.set_xlim(fmin, fmax)
            ph.set_ylabel("phase (deg)")
            ph.set_yticks([-180, -90, 0, 90, 180])
            if measured is None:
                ph.set_xlabel("frequency (Hz)")
            for ax in (mag, ph):
                ax.grid(True, alpha=0.3)
            mag.legend(fontsize="small")
    return fig


def impulse_response(models: Mapping[str, FirModel]):
    """The taps of each model, one panel per path, time in seconds.

    Parameters
    ----------
    models : mapping of str to FirModel
    """
    first = next(iter(models.values()))
    n, m = first.n_outputs, first.n_inputs
    fig, axes = _figure(n, m, size=(5.0 * m + 3.0, 2.8 * n + 1.0))
    for label, model in models.items():
        t = np.arange(model.n_taps) / model.fs
        for i in range(n):
            for j in range(m):
                axes[i, j].plot(t, model.taps[i, j], label=label)
    for ax in axes.flat:
        ax.set_xlabel("time (s)")
        ax.set_ylabel("tap")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize="small")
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
    t = np.arange(len(target)) / fs
    top, bottom = axes[0, 0], axes[1, 0]
    top.plot(t, target, "k", linewidth=1.2, label="target")
    for label, y in responses.items():
        top.plot(t, y, linewidth=0.8, label=label)
        bottom.plot(t, target - y, linewidth=0.8, label=label)
    top.set_ylabel(f"response ({unit})" if unit else "response")
    bottom.set_ylabel(f"error ({unit})" if unit else "error")
    bottom.set_xlabel("time (s)")
    top.set_title(title)
    for ax in (top, bottom):
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize="small")
    return fig


def _names(names: Sequence[str] | None, n: int, prefix: str) -> list[str]:
    return list(names) if names is not None else [f"{prefix}{i}" for i in range(n)]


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
                label=f"{name}: rejected, step halved",
            )
    ax.set_xlabel("rig run")
    ax.set_ylabel("NEE (dB)")
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize="small")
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
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize="small")
    axes[-1, 0].set_xlabel("rig run")
    axes[0, 0].set_title("Largest error per run")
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
    t = np.arange(d.shape[0]) / fs
    units = list(units) if units is not None else [""] * c
    for i, name in enumerate(_names(names, c, "y")):
        left, right = axes[i, 0], axes[i, 1]
        left.plot(t, d[:, i], "k", linewidth=1.0, label="target")
        left.plot(t, y[:, i], linewidth=0.7, label="response")
        right.plot(t, d[:, i] - y[:, i], color="tab:red", linewidth=0.7, label="error")
        unit = f" ({units[i]})" if units[i] else ""
        left.set_ylabel(name + unit)
        right.set_ylabel("error" + unit)
        for ax in (left, right):
            ax.grid(True, alpha=0.3)
            ax.legend(fontsize="small", loc="upper right")
    axes[-1, 0].set_xlabel("time (s)")
    axes[-1, 1].set_xlabel("time (s)")
    fig.suptitle(title)
    return fig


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
    rows = c + (drive is not None)
    fig, axes = _figure(rows, 1, size=(8.0, 2.6 * rows + 0.6))
    from .metrics import default_nperseg
    from .metrics import welch as psd

    nperseg = min(default_nperseg(fs) if nperseg is None else nperseg, d.shape[0])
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
        ax.set_ylabel(f"{name} PSD ({units[i]}²/Hz)" if units[i] else f"{name} PSD (/Hz)")
    if drive is not None:
        u = np.atleast_2d(np.asarray(drive, float).T).T
        _, su = welch(u)
        ax = axes[-1, 0]
        dunits = list(drive_units) if drive_units is not None else [""] * u.shape[1]
        for j, name in enumerate(_names(drive_names, u.shape[1], "u")):
            ax.semilogy(f, su[:, j], linewidth=0.8, label=f"drive {name}")
        unit = dunits[0] if len(set(dunits)) == 1 and dunits[0] else ""
        ax.set_ylabel(f"drive PSD ({unit}²/Hz)" if unit else "drive PSD (/Hz)")
    for ax in axes[:, 0]:
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize="small")
        if band is not None:
            ax.set_xlim(*band)
    axes[-1, 0].set_xlabel("frequency (Hz)")
    return fig


def cascade(values: np.ndarray, fs: float, *, delay: int | None = None):
    """The model x inverse cascade, one panel per (output, target) pair (Figs 3.10, 6.5).

    A perfect delayed inverse is a unit impulse at the delay on the diagonal and zero
    elsewhere.

    Parameters
    ----------
    values : array_like, shape (n_outputs, n_outputs, taps)
        :func:`dfid.ident.cascade`'s result.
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
