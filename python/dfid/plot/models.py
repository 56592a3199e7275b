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
