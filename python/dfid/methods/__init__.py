"""DFID update laws: each turns a played drive and its measured error into the next drive.

All follow :class:`Method`; :func:`dfid.replicate` runs any of them against any rig.
"""

from __future__ import annotations

from .base import Method
from .ilc import FreqILC, TimeILC
from .newton import NewtonILC
from .pulse_train import EBPTFxLMS, PTFxLMS, online_pass

__all__ = ["EBPTFxLMS", "FreqILC", "Method", "NewtonILC", "PTFxLMS", "TimeILC", "online_pass"]
