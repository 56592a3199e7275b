"""Loading the hardware drivers of the DAQ backends lazily, with a clear error."""

from __future__ import annotations

import importlib
from types import ModuleType

from ..exceptions import DaqError


def load_driver(module: str, hint: str) -> ModuleType:
    """Import a hardware driver package, or raise :class:`~dfid.exceptions.DaqError` with
    ``hint`` (what to install). ``OSError`` counts as missing: a binding whose native
    library (PortAudio, WaveForms) is absent fails that way."""
    try:
        return importlib.import_module(module)
    except (ImportError, OSError) as exc:
        raise DaqError(hint) from exc


def driver_available(module: str) -> bool:
    """Whether :func:`load_driver` would succeed for ``module``."""
    try:
        load_driver(module, "")
    except DaqError:
        return False
    return True
