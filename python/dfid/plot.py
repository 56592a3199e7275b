"""Figures, drawn with matplotlib's object API on a headless backend (the ``plot`` extra).

Each function takes the data it shows and returns a ``matplotlib.figure.Figure``.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping, Sequence

import numpy as np

from .exceptions import DfidError
from .models import FirModel, Frf

__all__ = [
    "available",
    "cascade",
    "channels",
    "comparison",
    "frf",
    "impulse_response",
    "max_error",
    "nee_history",
    "psd",
    "run_history",
    "study_nee",
    "study_runs_to_tol",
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


def _legend(ax) -> None:
    """The legend in a row above the axes, where it covers no data."""
    handles, labels = ax.get_legend_handles_labels()
    if handles:
        ax.legend(
            fontsize="small",
            loc="lower left",
            bbox_to_anchor=(0.0, 1.0),
            ncol=min(len(handles), 3),
            frameon=False,
        )


def _whole_runs(ax) -> None:
    from matplotlib.ticker import MaxNLocator

    ax.xaxis.set_major_locator(MaxNLocator(integer=True))


def _low_content(fs: float, x: np.ndarray) -> bool:
    """Whether 99 % of ``x``'s energy lies below fs / 20: then a log frequency axis."""
    spectrum = np.abs(np.fft.rfft(x - x.mean(axis=0), axis=0)) ** 2
    energy = np.cumsum(spectrum.sum(axis=1))
    if energy[-1] <= 0:
        return False
    f99 = np.searchsorted(energy, 0.99 * energy[-1]) * fs / x.shape[0]
    return bool(f99 < fs / 20)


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


def frf(
    models: Mapping[str, FirModel],
    measured: Frf | None = None,
    *,
    fmax: float | None = None,
    output_names: Sequence[str] | None = None,
    input_names: Sequence[str] | None = None,
    output_units: Sequence[str] | None = None,
    input_units: Sequence[str] | None = None,
    coherence_min: float = 0.75,
    excited: tuple[float, float] | None = None,
):
    """Magnitude and unwrapped phase of each model's FRF per path, with an H1 estimate and
    its coherence when given.

    The H1 estimate is drawn faded where the coherence is below ``coherence_min`` (there it
    measures noise, not the rig), and the phases are drawn only where it is above (a phase
    unwrapped through noise means nothing) and within ``excited``; the phase axis spans the
    H1 estimate's phase, so a model that departs from it leaves the axis visibly.

    Parameters
    ----------
    models : mapping of str to FirModel
    measured : Frf, optional
    fmax : float, optional
        Upper frequency in Hz (default Nyquist).
    output_names, input_names : sequence of str, optional
    output_units, input_units : sequence of str, optional
        For the magnitude axis label (output unit per input unit).
    coherence_min : float
    excited : (float, float), optional
        The band the identification drive excited (Hz); the phases are drawn within it.
    """
    first = next(iter(models.values()))
    n, m = first.n_outputs, first.n_inputs
    fmax = first.fs / 2 if fmax is None else fmax
    # Log-spaced from half the first H1 line (or fs / 10^4) up to fmax.
    fmin = fmax / 1e3 if measured is None else max(measured.freqs[1] / 2, fmax / 1e4)
    freqs = np.geomspace(fmin, fmax, 800)
    # Phase is unwrapped on a linear grid fine enough for the longest model's delay.
    step = first.fs / (4 * max(mod.n_taps for mod in models.values()))
    dense = np.arange(0.0, fmax + step, step)
    rows = 3 if measured is not None else 2
    fig, axes = _figure(rows * n, m, size=(5.0 * m + 3.0, 2.6 * rows * n))
    out = _names(output_names, n, "y")
    inp = _names(input_names, m, "u")
    trusted = np.ones((freqs.size, n), bool)
    if excited is not None:
        trusted &= ((freqs >= excited[0]) & (freqs <= excited[1]))[:, None]
    if measured is not None:
        keep = (measured.freqs > 0) & (measured.freqs <= fmax)
        if excited is not None:
            keep &= (measured.freqs >= excited[0]) & (measured.freqs <= excited[1])
        f = measured.freqs[keep]
        coherence = measured.coherence[keep]
        good = coherence >= coherence_min
        for i in range(n):
            trusted[:, i] &= np.interp(freqs, f, coherence[:, i]) >= coherence_min
    for label, model in models.items():
        H = model.frf(freqs)
        phase = np.unwrap(np.angle(model.frf(dense)), axis=0)
        for i in range(n):
            for j in range(m):
                axes[rows * i, j].loglog(freqs, np.abs(H[:, i, j]), label=label)
                ph = np.degrees(np.interp(freqs, dense, phase[:, i, j]))
                axes[rows * i + 1, j].semilogx(freqs, np.where(trusted[:, i], ph, np.nan))
    for i in range(n):
        for j in range(m):
            mag, ph = axes[rows * i, j], axes[rows * i + 1, j]
            if measured is not None:
                h = measured.H[keep, i, j]
                mag.loglog(f, np.abs(h), color="k", alpha=0.2, linewidth=0.6)
                mag.loglog(f, np.where(good[:, i], np.abs(h), np.nan), "k:", label="H1 (coherent)")
                phase = np.degrees(np.unwrap(np.angle(h)))
                ph.semilogx(f, np.where(good[:, i], phase, np.nan), "k:")
                if good[:, i].any():
                    low, high = phase[good[:, i]].min(), phase[good[:, i]].max()
                    ph.set_ylim(low - 90.0, high + 90.0)
                coh = axes[rows * i + 2, j]
                coh.semilogx(f, coherence[:, i], "k", linewidth=0.8)
                coh.axhline(coherence_min, color="r", linewidth=0.8, linestyle="--")
                coh.set_ylim(0, 1.05)
                coh.set_ylabel("coherence")
                coh.set_xlabel("frequency (Hz)")
            mag.set_title(f"{out[i]} / {inp[j]}", loc="right", fontsize="medium")
            unit = ""
            if output_units and input_units:
                unit = f" ({output_units[i]}/{input_units[j]})"
            mag.set_ylabel("|H|" + unit)
            for ax in axes[rows * i : rows * (i + 1), j]:
                ax.set_xlim(fmin, fmax)
                ax.grid(True, which="both", alpha=0.3)
            ph.set_ylabel("phase, unwrapped (deg)")
            if measured is None:
                ph.set_xlabel("frequency (Hz)")
            _legend(mag)
    return fig


def impulse_response(
    models: Mapping[str, FirModel],
    *,
    output_names: Sequence[str] | None = None,
    input_names: Sequence[str] | None = None,
    output_units: Sequence[str] | None = None,
    input_units: Sequence[str] | None = None,
):
    """The taps of each model, one titled panel per path, against time in seconds.

    A least-squares FIR's last taps often carry a spike: the window ends before the rig's
    response has died out, and the last taps absorb what lies beyond; the window's end is
    marked.

    Parameters
    ----------
    models : mapping of str to FirModel
    output_names, input_names : sequence of str, optional
    output_units, input_units : sequence of str, optional
        A tap is in output unit per input unit.
    """
    first = next(iter(models.values()))
    n, m = first.n_outputs, first.n_inputs
    out = _names(output_names, n, "y")
    inp = _names(input_names, m, "u")
    fig, axes = _figure(n, m, size=(5.0 * m + 3.0, 2.8 * n + 1.0))
    for label, model in models.items():
        t = np.arange(model.n_taps) / model.fs
        for i in range(n):
            for j in range(m):
                axes[i, j].plot(t, model.taps[i, j], linewidth=0.8, label=label)
    end = max(mod.n_taps for mod in models.values()) / first.fs
    for i in range(n):
        for j in range(m):
            ax = axes[i, j]
            ax.axvline(end, color="0.5", linestyle="--", linewidth=0.8, label="end of window")
            ax.set_title(f"{out[i]} / {inp[j]}", loc="right", fontsize="medium")
            ax.set_xlabel("time (s)")
            unit = f" ({output_units[i]}/{input_units[j]})" if output_units and input_units else ""
            ax.set_ylabel("impulse response" + unit)
            ax.grid(True, alpha=0.3)
    _legend(axes[0, 0])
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
    t = np.arange(len(target)) / fs
    peak = max(float(np.max(np.abs(target - y))) for _, y in runs.values())
    for k, (label, (curve, y)) in enumerate(runs.items()):
        color = f"C{k}"
        curve = np.asarray(curve, float)
        top.plot(np.arange(curve.size), curve, marker="o", markersize=3, color=color, label=label)
        ax = axes[k + 1, 0]
        ax.plot(t, target - y, color=color, linewidth=0.7)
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
    t = np.arange(e.size) / fs
    ax.plot(t, e, color="tab:red", linewidth=0.6, label="error")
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
    t = np.arange(u.shape[0]) / fs
    units = list(units) if units is not None else [""] * m
    for i, name in enumerate(_names(names, m, "u")):
        ax = axes[i]
        ax.plot(t, u[:, i], linewidth=0.7, label="drive")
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
                ax.plot(t[at], u[at, i], ".", color="tab:red", markersize=4, label="at a limit")
        ax.set_ylabel(name + (f" ({units[i]})" if units[i] else ""))
        ax.grid(True, alpha=0.3)
        _legend(ax)
    axes[-1].set_xlabel("time (s)")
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
    drive_rows = 0
    if drive is not None:
        drive_rows = len(set(drive_units)) if drive_units is not None else 1
    rows = c + drive_rows
    fig, axes = _figure(rows, 1, size=(8.0, 2.6 * rows + 0.6))
    from .metrics import default_nperseg
    from .metrics import welch as psd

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


def study_nee(
    panels: Mapping[str, Mapping[str, np.ndarray]],
    *,
    tol_db: float | None = None,
    title: str = "Worst channel's NEE per run: median over seeds, band from best to worst",
):
    """A sweep's NEE against run, a panel per condition and a line per method.

    Parameters
    ----------
    panels : mapping of str to mapping of str to array_like, shape (points, runs)
        Per panel label, per method: each point's worst-channel NEE per run (dB), NaN past
        a point's last run.
    tol_db : float, optional
        The study's tolerance, drawn as a line.
    title : str
    """
    n = max(1, len(panels))
    cols = min(n, 4)
    rows = -(-n // cols)
    fig, axes = _figure(rows, cols, size=(3.2 * cols + 1.5, 2.6 * rows + 1.0))
    for ax, (label, methods) in zip(axes.flat, panels.items(), strict=False):
        for method, curves in methods.items():
            c = np.asarray(curves, float)
            runs = np.arange(c.shape[1])
            with np.errstate(all="ignore"), warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)  # a run no point reached
                median = np.nanmedian(c, axis=0)
                low, high = np.nanmin(c, axis=0), np.nanmax(c, axis=0)
            (line,) = ax.plot(runs, median, label=f"{method} ({c.shape[0]})")
            ax.fill_between(runs, low, high, color=line.get_color(), alpha=0.2, linewidth=0)
        if tol_db is not None:
            ax.axhline(tol_db, color="0.4", linestyle=":", linewidth=1)
        ax.set_title(label, fontsize="small")
        ax.set_xlabel("run")
        ax.set_ylabel("NEE (dB)")
        ax.grid(True, alpha=0.3)
        _whole_runs(ax)
        ax.legend(fontsize="x-small", loc="upper right", frameon=False)
    for ax in list(axes.flat)[len(panels) :]:
        ax.set_visible(False)
    fig.suptitle(title)
    return fig


def study_runs_to_tol(
    groups: Mapping[str, Sequence[int | None]],
    *,
    tol_db: float,
    budget: int,
):
    """The distribution of runs to the tolerance: per group, the share of its points that
    had reached it by each run (a line that ends below 100 % left points short of it).

    Parameters
    ----------
    groups : mapping of str to sequence of int or None
        Per label (e.g. method), each point's runs to the tolerance (None: not reached).
    tol_db : float
    budget : int
        The largest run budget (the x axis' end).
    """
    fig, axes = _figure()
    ax = axes[0, 0]
    runs = np.arange(budget + 1)
    for label, reached in groups.items():
        r = np.array([np.inf if x is None else x for x in reached], float)
        share = 100.0 * np.mean(r[:, None] <= runs[None, :], axis=0) if r.size else runs * 0.0
        ax.step(runs, share, where="post", label=f"{label} ({r.size} points)")
    ax.set_xlabel("rig runs (run 0 plays the initial drive)")
    ax.set_ylabel(f"points at {tol_db:g} dB (%)")
    ax.set_ylim(0, 102)
    ax.grid(True, alpha=0.3)
    _whole_runs(ax)
    _legend(ax)
    fig.suptitle(f"Share of the points whose every channel had reached {tol_db:g} dB NEE")
    return fig
