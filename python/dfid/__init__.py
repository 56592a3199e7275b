"""dfid: drive file identification for test rigs.

Identify a rig, iterate drives until its response matches a target, export the drive.
Arrays are float64 ``(samples, channels)`` in SI units; every random thing takes a seed.
"""

from __future__ import annotations

from . import (
    acoustic,
    benches,
    convergence,
    daq,
    edit,
    exceptions,
    ident,
    inverse,
    io,
    methods,
    metrics,
    models,
    plants,
    prepare,
    reach,
    signals,
)
from .alignment import align
from .exceptions import (
    DaqError,
    DfidError,
    DivergenceError,
    DriveLimitError,
    FileFormatError,
    NonFiniteError,
    ParameterError,
    SessionError,
    ShapeError,
    SingularError,
)
from .gate import MeasurementGate
from .limits import DriveLimits, ResponseLimits
from .methods import EBPTFxLMS, FreqILC, NewtonILC, PTFxLMS, TimeILC
from .models import FirModel, Frf, StateSpace, TransferFunction
from .plants import Plant
from .reach import ReachWarning
from .replicate import (
    ClipWarning,
    ConvergenceWarning,
    LagWarning,
    ReplicationResult,
    ResponseWarning,
    replicate,
)
from .rig import ModelRig, Rig, SimulatedRig


def __getattr__(name: str) -> str:
    # __version__ from the installed metadata, read when first asked for: importing
    # importlib.metadata costs 60 ms, a fifth of `import dfid`.
    if name == "__version__":
        from importlib import metadata

        return metadata.version("dfid")
    raise AttributeError(f"module 'dfid' has no attribute {name!r}")


__all__ = [
    "ClipWarning",
    "ConvergenceWarning",
    "DaqError",
    "DfidError",
    "DivergenceError",
    "DriveLimitError",
    "DriveLimits",
    "FileFormatError",
    "EBPTFxLMS",
    "FirModel",
    "FreqILC",
    "LagWarning",
    "Frf",
    "MeasurementGate",
    "ModelRig",
    "NewtonILC",
    "NonFiniteError",
    "PTFxLMS",
    "ParameterError",
    "Plant",
    "ReachWarning",
    "ReplicationResult",
    "ResponseLimits",
    "ResponseWarning",
    "SessionError",
    "Rig",
    "ShapeError",
    "SimulatedRig",
    "SingularError",
    "StateSpace",
    "TimeILC",
    "TransferFunction",
    "acoustic",
    "align",
    "benches",
    "convergence",
    "daq",
    "edit",
    "exceptions",
    "gate",
    "ident",
    "inverse",
    "io",
    "methods",
    "metrics",
    "models",
    "plants",
    "prepare",
    "reach",
    "replicate",
    "signals",
]
