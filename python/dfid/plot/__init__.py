"""Figures, drawn with matplotlib's object API on a headless backend (the ``plot`` extra).

Each function takes the data it shows and returns a ``matplotlib.figure.Figure``. The
modules hold them by subject: :mod:`~dfid.plot.models`, :mod:`~dfid.plot.runs`,
:mod:`~dfid.plot.spectra` and :mod:`~dfid.plot.study`.
"""

from __future__ import annotations

from .base import available
from .models import frf, impulse_response
from .runs import (
    channels,
    comparison,
    drive_limits,
    error_events,
    max_error,
    nee_history,
    run_history,
    time_histories,
)
from .spectra import cascade, psd
from .study import study_nee, study_runs_to_tol

__all__ = [
    "available",
    "cascade",
    "channels",
    "comparison",
    "drive_limits",
    "error_events",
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
