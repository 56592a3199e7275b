"""The exceptions dfid raises. Each subclasses the builtin a caller would catch anyway."""

from __future__ import annotations

__all__ = [
    "MissingDependencyError",
    "DaqError",
    "DfidError",
    "DivergenceError",
    "DriveLimitError",
    "FileFormatError",
    "NonFiniteError",
    "ParameterError",
    "SessionError",
    "ShapeError",
    "SingularError",
]


class DfidError(Exception):
    """Base class of every error dfid raises on purpose."""


class ShapeError(DfidError, ValueError):
    """An array has the wrong rank or shape, or two lengths disagree."""


class ParameterError(DfidError, ValueError):
    """A scalar argument is out of range: a step size ≤ 0, zero taps, an unknown option."""


class NonFiniteError(DfidError, ValueError):
    """An input holds NaN or infinity."""


class DivergenceError(DfidError, ArithmeticError):
    """An adaptive loop or a simulation blew up (weights or state left the finite range)."""


class SingularError(DfidError, ArithmeticError):
    """A linear system is singular: the data do not determine the answer."""


class DriveLimitError(DfidError, ValueError):
    """A drive exceeds the rig's actuator limits; it was not played."""


class DaqError(DfidError, OSError):
    """A data-acquisition device failed or refused a request."""


class FileFormatError(DfidError, ValueError):
    """A file is not the format it claims, or is truncated or inconsistent."""


class MissingDependencyError(ParameterError, ImportError):
    """An optional package a feature needs is not installed (the message names the extra)."""


class SessionError(DfidError, RuntimeError):
    """A session folder cannot be created, loaded or resumed as asked."""
