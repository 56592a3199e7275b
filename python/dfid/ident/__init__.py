"""System identification: FIR models by LMS (thesis 2.2.3) or least squares, H1, H2 and Hv
frequency response estimates with coherence (2.2.2), the rig's noise floor, state-space
realizations by ERA (App. C.2), and transfer functions fitted to a frequency response (scipy
has no ``invfreqz``)."""

from __future__ import annotations

from .checks import (
    NoiseFitWarning,
    NoiseFloor,
    SilentFloorWarning,
    UncoveredTargetWarning,
    WeakDriveWarning,
    dead_band_excess,
    noise_fit,
    noise_floor,
    uncovered,
)
from .lms import LMS_NORMALIZED_MU, LMS_SAFETY, LmsFitWarning, lms
from .lstsq import CAMPAIGN_RIDGE, RIDGES, lstsq, select_ridge
from .realization import era, fit_tf
from .spectral import ESTIMATORS, frf, h1

__all__ = [
    "CAMPAIGN_RIDGE",
    "LMS_NORMALIZED_MU",
    "LMS_SAFETY",
    "ESTIMATORS",
    "RIDGES",
    "dead_band_excess",
    "era",
    "fit_tf",
    "frf",
    "h1",
    "lms",
    "LmsFitWarning",
    "NoiseFitWarning",
    "NoiseFloor",
    "SilentFloorWarning",
    "UncoveredTargetWarning",
    "WeakDriveWarning",
    "noise_floor",
    "uncovered",
    "lstsq",
    "noise_fit",
    "select_ridge",
]
