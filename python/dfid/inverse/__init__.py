"""Inverse designers: delayed FIR inverses of a model by Fx-LMS (thesis 2.3) or least
squares, the ZMETC stable inverse of a transfer function (3.4.2, eqs 3.8-3.10), the
model-inverse cascade that checks them (Figs 3.10, 6.5), and regularized line-by-line
inverses of a frequency response (truncated SVD, Tikhonov by GCV or the L-curve)."""

from __future__ import annotations

from .fir import cascade, fxlms_inverse, lstsq_inverse, zmetc_inverse
from .lines import (
    RULES,
    LineInverse,
    initial_drive,
    line_inverse,
    record_inverse,
    response_on_lines,
    weighted_inverse,
)

__all__ = [
    "RULES",
    "LineInverse",
    "cascade",
    "fxlms_inverse",
    "initial_drive",
    "line_inverse",
    "record_inverse",
    "response_on_lines",
    "lstsq_inverse",
    "weighted_inverse",
    "zmetc_inverse",
]
