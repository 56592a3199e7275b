"""Figures of a model: its FRF (with the measured one and the coherence) and its impulse
responses."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from ..models import FirModel, Frf
from .base import _figure, _legend, _names

__all__ = ["frf", "impulse_response"]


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

    A model of more than :data:`ALL_PATHS` paths is drawn path by path for each output's
    dominant input only (:func:`dominant_paths`): a 12 × 7 grid is 84 panels nobody reads.
    """
    first = next(iter(models.values()))
    n, m = first.n_outputs, first.n_inputs
    paths = dominant_paths(first)
    fmax = first.fs / 2 if fmax is None else fmax
    # Log-spaced from half the first H1 line (or fs / 10^4) up to fmax.
    fmin = fmax / 1e3 if measured is None else max(measured.freqs[1] / 2, fmax / 1e4)
    freqs = np.geomspace(fmin, fmax, 800)
    # Phase is unwrapped on a linear grid fine enough for the longest model's delay.
    step = first.fs / (4 * max(mod.n_taps for mod in models.values()))
    dense = np.arange(0.0, fmax + step, step)
    rows = 3 if measured is not None else 2
    grid_rows, cols, place = _layout(paths, n, m)
    fig, axes = _figure(rows * grid_rows, cols, size=(5.0 * cols + 3.0, 2.6 * rows * grid_rows))
    _hide_unused(axes, len(paths), grid_rows, cols, rows)
    _say_which(fig, paths, n, m)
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
        for k, (i, j) in enumerate(paths):
            row, col = place(k)
            axes[rows * row, col].loglog(freqs, np.abs(H[:, i, j]), label=label)
            ph = np.degrees(np.interp(freqs, dense, phase[:, i, j]))
            axes[rows * row + 1, col].semilogx(freqs, np.where(trusted[:, i], ph, np.nan))
    for k, (i, j) in enumerate(paths):
        row, col = place(k)
        panels = axes[rows * row : rows * (row + 1), col]
        if measured is not None:
            _measured(panels, f, measured.H[keep, i, j], good[:, i], coherence[:, i], coherence_min)
        unit = ""
        if output_units and input_units:
            unit = f" ({output_units[i]}/{input_units[j]})"
        panels[0].set_title(f"{out[i]} / {inp[j]}", loc="right", fontsize="medium")
        panels[0].set_ylabel("|H|" + unit)
        for ax in panels:
            ax.set_xlim(fmin, fmax)
            ax.grid(True, which="both", alpha=0.3)
        panels[1].set_ylabel("phase, unwrapped (deg)")
        if measured is None:
            panels[1].set_xlabel("frequency (Hz)")
        _legend(panels[0])
    return fig


def _measured(panels, f, h, good, coherence, coherence_min: float) -> None:
    """One path's H1 estimate on its magnitude and phase panels (faded where incoherent) and
    its coherence on the third."""
    mag, ph, coh = panels
    mag.loglog(f, np.abs(h), color="k", alpha=0.2, linewidth=0.6)
    mag.loglog(f, np.where(good, np.abs(h), np.nan), "k:", label="H1 (coherent)")
    phase = np.degrees(np.unwrap(np.angle(h)))
    ph.semilogx(f, np.where(good, phase, np.nan), "k:")
    if good.any():
        ph.set_ylim(phase[good].min() - 90.0, phase[good].max() + 90.0)
    coh.semilogx(f, coherence, "k", linewidth=0.8)
    coh.axhline(coherence_min, color="r", linewidth=0.8, linestyle="--")
    coh.set_ylim(0, 1.05)
    coh.set_ylabel("coherence")
    coh.set_xlabel("frequency (Hz)")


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

    A model of more than :data:`ALL_PATHS` paths shows each output's dominant path only, as
    :func:`frf` does.
    """
    first = next(iter(models.values()))
    n, m = first.n_outputs, first.n_inputs
    out = _names(output_names, n, "y")
    inp = _names(input_names, m, "u")
    paths = dominant_paths(first)
    grid_rows, cols, place = _layout(paths, n, m)
    fig, axes = _figure(grid_rows, cols, size=(5.0 * cols + 3.0, 2.8 * grid_rows + 1.0))
    _hide_unused(axes, len(paths), grid_rows, cols, 1)
    _say_which(fig, paths, n, m)
    for label, model in models.items():
        t = np.arange(model.n_taps) / model.fs
        for k, (i, j) in enumerate(paths):
            axes[place(k)].plot(t, model.taps[i, j], linewidth=0.8, label=label)
    end = max(mod.n_taps for mod in models.values()) / first.fs
    for k, (i, j) in enumerate(paths):
        ax = axes[place(k)]
        ax.axvline(end, color="0.5", linestyle="--", linewidth=0.8, label="end of window")
        ax.set_title(f"{out[i]} / {inp[j]}", loc="right", fontsize="medium")
        ax.set_xlabel("time (s)")
        unit = f" ({output_units[i]}/{input_units[j]})" if output_units and input_units else ""
        ax.set_ylabel("impulse response" + unit)
        ax.grid(True, alpha=0.3)
    _legend(axes[0, 0])
    return fig


#: Paths a model figure draws all of; beyond, each output's dominant path only.
ALL_PATHS = 16
#: Panels side by side when only the dominant paths are drawn.
_COLUMNS = 3


def dominant_paths(model: FirModel) -> list[tuple[int, int]]:
    """The (output, input) paths a model figure draws: all of them for a model of at most
    :data:`ALL_PATHS`, else for each output the input whose taps carry the most energy.

    Parameters
    ----------
    model : FirModel
    """
    n, m = model.n_outputs, model.n_inputs
    if n * m <= ALL_PATHS:
        return [(i, j) for i in range(n) for j in range(m)]
    energy = np.sum(model.taps**2, axis=2)
    return [(i, int(np.argmax(energy[i]))) for i in range(n)]


def _layout(paths: list[tuple[int, int]], n: int, m: int):
    """The panels' grid (rows, columns) and where path ``k`` goes: the model's own grid for
    all paths, else :data:`_COLUMNS` to a row."""
    if len(paths) == n * m:
        return n, m, lambda k: paths[k]
    rows = -(-len(paths) // _COLUMNS)
    return rows, _COLUMNS, lambda k: divmod(k, _COLUMNS)


def _hide_unused(axes, used: int, grid_rows: int, cols: int, rows: int) -> None:
    """Turn off the panels of a last row no path fills."""
    for k in range(used, grid_rows * cols):
        row, col = divmod(k, cols)
        for ax in axes[rows * row : rows * (row + 1), col]:
            ax.set_axis_off()


def _say_which(fig, paths: list[tuple[int, int]], n: int, m: int) -> None:
    if len(paths) < n * m:
        fig.suptitle(
            f"each output's dominant path: {len(paths)} of the model's {n * m} (all are in it)"
        )
