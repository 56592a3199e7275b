"""Modules imported where they are first used, so that ``import dfid`` (and ``dfid --help``)
does not wait for scipy: ``scipy = lazy("scipy")`` behaves as ``import scipy.signal`` does
once an attribute is asked for, ``sps = lazy("scipy.signal")`` as ``from scipy import signal
as sps``."""

from __future__ import annotations

import importlib
import types


class _Lazy(types.ModuleType):
    """Stands for the module ``name`` until one of its attributes is used."""

    def __getattr__(self, attr: str) -> object:
        if attr.startswith("__"):  # copy, pickle and inspect probe these: not the module's
            raise AttributeError(attr)
        module = importlib.import_module(self.__name__)
        try:
            return getattr(module, attr)
        except AttributeError:  # a submodule its package does not import by itself
            return importlib.import_module(f"{self.__name__}.{attr}")


def lazy(name: str) -> types.ModuleType:
    """A stand-in for the module ``name``, imported at its first use.

    Parameters
    ----------
    name : str
        e.g. ``"scipy"`` or ``"scipy.signal"``.
    """
    return _Lazy(name)
