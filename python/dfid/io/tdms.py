"""TDMS (National Instruments), through ``npTDMS``."""

from __future__ import annotations

import os

import numpy as np

from ..exceptions import FileFormatError
from .base import TimeHistory, atomic_write, format_errors, library


def write_tdms(path: str | os.PathLike, history: TimeHistory, *, group: str = "dfid") -> None:
    """TDMS: one group, a channel per column with NI's waveform properties
    (``wf_increment`` s, ``wf_start_offset``, ``unit_string``).

    Parameters
    ----------
    path : path
    history : TimeHistory
    group : str
    """
    nptdms = library("nptdms", "npTDMS")
    objects = [nptdms.GroupObject(group)]
    for c in range(history.n_channels):
        props = {
            "wf_increment": 1.0 / history.fs,
            "wf_start_offset": 0.0,
            "wf_samples": history.data.shape[0],
            "unit_string": history.units[c],
        }
        objects.append(
            nptdms.ChannelObject(group, history.names[c], history.data[:, c], properties=props)
        )

    def payload(fh) -> None:
        with nptdms.TdmsWriter(fh) as writer:
            writer.write_segment(objects)

    atomic_write(path, payload)


@format_errors
def read_tdms(path: str | os.PathLike, *, group: str | None = None) -> TimeHistory:
    """The channels of one TDMS group (the first holding data unless ``group`` is given),
    sampled evenly (``wf_increment``) and of one length.

    Parameters
    ----------
    path : path
    group : str, optional

    Returns
    -------
    TimeHistory
    """
    nptdms = library("nptdms", "npTDMS")
    try:
        tdms = nptdms.TdmsFile.read(path)
    except Exception as exc:  # npTDMS raises ValueError, KeyError, struct errors...
        raise FileFormatError(f"{path}: not a readable TDMS file ({exc})") from None
    groups = [g for g in tdms.groups() if g.channels()]
    if group is not None:
        groups = [g for g in groups if g.name == group]
    if not groups:
        raise FileFormatError(
            f"{path}: no TDMS group with channels" + (f" named {group!r}" if group else "")
        )
    chosen = groups[0].channels()
    steps = [c.properties.get("wf_increment") for c in chosen]
    if any(s is None or float(s) <= 0 for s in steps):
        raise FileFormatError(f"{path}: a channel has no wf_increment (sample interval)")
    if np.ptp(np.array(steps, float)) > 1e-9 * float(steps[0]):
        raise FileFormatError(f"{path}: the channels have different sample intervals")
    data = [np.asarray(c[:], dtype=np.float64) for c in chosen]
    if len({d.size for d in data}) > 1:
        raise FileFormatError(f"{path}: the channels have different lengths")
    units = [str(c.properties.get("unit_string", "")) for c in chosen]
    return TimeHistory(
        np.column_stack(data), 1.0 / float(steps[0]), [c.name for c in chosen], units
    )
