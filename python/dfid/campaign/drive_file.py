"""A drive written for a rig controller and checked as written: what the file holds, read
back, keeps every limit the drive was played within (a 16-bit file's rounding can put a step
at a limit over it)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .. import io
from ..exceptions import DriveLimitError
from ..limits import DriveLimits

__all__ = ["RPC3_MARGIN", "write_rpc3_within"]

#: How far inside the limits (a share) the RPC III file's drive is clipped when rounding
#: to 32-bit floats would put a sample at a limit over it.
RPC3_MARGIN = 1e-5


def _inside(limits: DriveLimits, margin: float) -> DriveLimits:
    """``limits`` moved ``margin`` (a share) inside each bound."""

    def shrink(bound: object, toward: float) -> object:
        if bound is None:
            return None
        b = np.asarray(bound, float)
        return (b - np.sign(b - toward) * margin * np.abs(b)).tolist()

    return DriveLimits(
        min=shrink(limits.min, np.inf),
        max=shrink(limits.max, -np.inf),
        max_rate=shrink(limits.max_rate, 0.0),
        max_rms=shrink(limits.max_rms, 0.0),
    )


def write_rpc3_within(path: Path, drive: io.TimeHistory, limits: list[DriveLimits]) -> None:
    """The drive as RPC III for the controller, checked against the limits as written:
    16-bit if its quantisation keeps them, else 32-bit floats, else 32-bit floats of the
    drive clipped :data:`RPC3_MARGIN` inside them (a step at a limit that rounding would
    push over it).

    Parameters
    ----------
    path : Path
    drive : TimeHistory
    limits : list of DriveLimits
        Every set the drive must keep.

    Raises
    ------
    DriveLimitError
        No way of writing it keeps them.
    """
    data = drive.data
    for data_type, margin in (
        ("SHORT_INTEGER", 0.0),
        ("FLOATING_POINT", 0.0),
        ("FLOATING_POINT", RPC3_MARGIN),
    ):
        if margin:
            for lim in limits:
                data = _inside(lim, margin).clip(data, drive.fs)
        written = io.TimeHistory(data, drive.fs, drive.names, drive.units)
        io.write(path, written, data_type=data_type)
        back = io.read(path).data
        broken = [v for lim in limits for v in lim.violations(back, drive.fs)]
        if not broken:
            return
    raise DriveLimitError(
        f"{path}: the drive breaks the limits once written as RPC III ({broken[0]}): "
        "nothing over them leaves dfid"
    )
