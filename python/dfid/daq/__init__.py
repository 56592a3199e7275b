"""Rigs behind a data-acquisition device: the simulated acoustic room of thesis chapter 7,
and backends for real hardware whose drivers load only when a rig is made (each module has
``available()``)."""

from __future__ import annotations

from . import analog_discovery, sound_device
from .analog_discovery import AnalogDiscoveryRig
from .layout import LAYOUTS, Layout
from .room import CONFIGURATIONS, AcousticRoom
from .sound_device import SoundDeviceRig

__all__ = [
    "CONFIGURATIONS",
    "LAYOUTS",
    "AcousticRoom",
    "AnalogDiscoveryRig",
    "Layout",
    "SoundDeviceRig",
    "analog_discovery",
    "sound_device",
]
