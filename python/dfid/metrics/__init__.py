"""How close a response is to its target: errors in time (``errors``) and frequency
(``spectra``), shock response spectra (``shock``), fatigue (``fatigue``), the standards'
global errors (``global_error``), and how a replication scores its runs (``scoring``)."""

from __future__ import annotations

from .errors import max_abs_error, nee, nee_db, rms_error, rms_ratio_db, trac
from .fatigue import (
    damage_in_time,
    pseudo_damage,
    pseudo_damage_ratio,
    rainflow,
    repeated_damage,
)
from .global_error import GlobalError, global_asd_error, global_rms_error, global_srs_error
from .scoring import Criterion, TargetMetrics, summary
from .shock import SRS_KINDS, default_srs_freqs, srs
from .spectra import AsdError, asd_error, default_nperseg, spectral_nee, spectral_nee_db, welch

__all__ = [
    "AsdError",
    "Criterion",
    "GlobalError",
    "SRS_KINDS",
    "asd_error",
    "damage_in_time",
    "default_nperseg",
    "default_srs_freqs",
    "global_asd_error",
    "global_rms_error",
    "global_srs_error",
    "max_abs_error",
    "nee",
    "nee_db",
    "pseudo_damage",
    "pseudo_damage_ratio",
    "rainflow",
    "repeated_damage",
    "rms_error",
    "rms_ratio_db",
    "spectral_nee",
    "spectral_nee_db",
    "srs",
    "summary",
    "TargetMetrics",
    "trac",
    "welch",
]
