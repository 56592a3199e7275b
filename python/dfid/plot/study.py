"""A sweep study's figures: the NEE reached and the runs to the tolerance, per method and
condition."""

from __future__ import annotations

import warnings
from collections.abc import Mapping, Sequence

import numpy as np

from .base import _figure, _legend, _whole_runs

__all__ = ["study_nee", "study_runs_to_tol"]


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
