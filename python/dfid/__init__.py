"""dfid: drive file identification for test rigs.

Identify a rig, iterate drives until its response matches a target, export the drive.
Arrays are float64 ``(samples, channels)`` in SI units; every random thing takes a seed.
"""

from __future__ import annotations

from . import benches, exceptions, ident, metrics, plants, signals
from .exceptions import (
    DaqError,
    DfidError,
    DivergenceError,
    DriveLimitError,
    NonFiniteError,
    ParameterError,
    ShapeError,
    SingularError,
)
from .ident import FirModel, Frf, StateSpace
from .plants import Plant
from .rig import Rig, SimulatedRig

__version__ = "0.1.0"

__all__ = [
    "DaqError",
    "DfidError",
    "DivergenceError",
    "DriveLimitError",
    "FirModel",
    "Frf",
    "NonFiniteError",
    "ParameterError",
    "Plant",
    "Rig",
    "ShapeError",
    "SimulatedRig",
    "SingularError",
    "StateSpace",
    "benches",
    "exceptions",
    "ident",
    "metrics",
    "plants",
    "signals",
]
