"""The one timing rule of the benchmark scripts: the median of repeated calls."""

from __future__ import annotations

import statistics
import time


def median_seconds(f, repeats: int) -> float:
    """Median wall time of ``repeats`` calls of ``f()``, in seconds."""
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        f()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)
