"""Figures, drawn with matplotlib's object API on a headless backend (the ``plot`` extra).

Each function takes the data it shows and returns a ``matplotlib.figure.Figure``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from .exceptions import DfidError
from .ident import FirModel, Frf

__all__ = ["available", "frf", "impulse_response", "nee_history", "time_histories"]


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
