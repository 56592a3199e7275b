"""What every figure shares: the headless backend, a figure and its legend, and channel names."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..exceptions import DfidError

__all__ = ["available"]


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


def _names(names: Sequence[str] | None, n: int, prefix: str) -> list[str]:
    return list(names) if names is not None else [f"{prefix}{i}" for i in range(n)]


#: Points a time history's line is drawn with at most: a longer record is drawn as the
#: minimum and maximum of each of half as many equal stretches, in the order they come, so
#: that every peak stays and a 20-minute record costs what a screen can show.
LINE_POINTS = 2000


def _thinned(fs: float, x: np.ndarray, points: int = LINE_POINTS) -> tuple[np.ndarray, np.ndarray]:
    """The times (s) and values of ``x`` (``(samples,)``) as at most ``points`` points."""
    n = x.shape[0]
    if n <= points:
        return np.arange(n) / fs, x
    bins = points // 2
    width = -(-n // bins)
    padded = np.pad(x, (0, bins * width - n), mode="edge").reshape(bins, width)
    pair = np.sort(np.stack([padded.argmin(axis=1), padded.argmax(axis=1)], axis=1), axis=1)
    index = np.minimum((pair + width * np.arange(bins)[:, None]).ravel(), n - 1)
    return index / fs, x[index]


def _marks(at: np.ndarray, points: int = LINE_POINTS) -> np.ndarray:
    """The indices of ``at`` (bool), at most about ``points`` of them, evenly taken."""
    index = np.flatnonzero(at)
    return index[:: max(1, -(-index.size // points))]
