"""A target file made into a campaign's target: read in any :mod:`dfid.io` format,
prepared as ``[target.prepare]`` says, its channels matched to the rig's outputs by name and
unit, and its rate checked against the rig's."""

from __future__ import annotations

import numpy as np

from ..exceptions import FileFormatError, ParameterError, ShapeError
from ..io import TimeHistory
from ..io import read as read_history
from ..prepare import prepare
from ..rig import Rig
from .inputs import FileTarget, Prepare
from .spec import Campaign

__all__ = ["read_file", "read_target"]


def read_file(c: Campaign, table: str, name: str, value: str) -> TimeHistory:
    """The ``dfid.io`` file ``[table] name = value`` names, or this campaign's error on that
    key: the file is missing, or not one ``dfid.io`` reads.

    Parameters
    ----------
    c : Campaign
    table, name, value : str
    """
    try:
        return read_history(c.path(value))
    except (FileNotFoundError, FileFormatError, ParameterError, ShapeError) as exc:
        raise c.error(table, name, str(exc)) from None


def read_target(c: Campaign, spec: FileTarget, rig: Rig) -> TimeHistory:
    """``[target] file`` as the rig's target.

    Parameters
    ----------
    c : Campaign
    spec : FileTarget
    rig : Rig

    Raises
    ------
    ConfigError
        On ``[target] file``: the file's channels, names, units or rate do not fit the rig,
        or preparing it found a drop-out or a spike.
    """
    history = read_file(c, "target", "file", spec.file)
    if spec.prepare is not None:
        history = _prepared(c, history, spec.prepare, rig)
    if history.n_channels != rig.n_outputs:
        raise c.error(
            "target",
            "file",
            f"the target has {history.n_channels} channels but the rig has {rig.n_outputs} outputs",
        )
    history = _matched(c, history, rig)
    if not np.isclose(history.fs, rig.fs, rtol=1e-9):
        hint = (
            "; [target.prepare] resample = true resamples it"
            if spec.prepare is not None
            else "; a [target.prepare] table resamples it (resample = true by default)"
        )
        raise c.error(
            "target",
            "file",
            f"the target is sampled at {history.fs:g} Hz, the rig at {rig.fs:g}" + hint,
        )
    return history


def _matched(c: Campaign, history: TimeHistory, rig: Rig) -> TimeHistory:
    """The target's channels in the order of the rig's outputs, matched by name when both
    name their channels (a file's default ``ch1``... and a simulated rig's ``y0``... name
    nothing), and refused when the names or the units disagree."""
    names, units = tuple(rig.output_names), tuple(rig.output_units)
    generic = tuple(f"ch{i + 1}" for i in range(history.n_channels))
    unnamed = tuple(f"y{i}" for i in range(rig.n_outputs))  # a SimulatedRig's default
    if (
        history.names != generic
        and names != unnamed
        and len(set(names)) == len(names) == len(set(history.names))
    ):
        if set(history.names) != set(names):
            raise c.error(
                "target",
                "file",
                f"its channels {list(history.names)} are not the rig's outputs "
                f"{list(names)}: name its columns as the rig names them (or leave them "
                "unnamed to take them in order)",
            )
        order = [history.names.index(n) for n in names]
        if order != list(range(len(order))):
            history = TimeHistory(
                history.data[:, order],
                history.fs,
                names,
                tuple(history.units[i] for i in order),
            )
    for i, (got, want) in enumerate(zip(history.units, units, strict=True)):
        if got and want and got != want:
            raise c.error(
                "target",
                "file",
                f"its channel {history.names[i]!r} is in {got!r} but the rig's output "
                f"{names[i]!r} in {want!r}",
            )
    return history


def _prepared(c: Campaign, history: TimeHistory, spec: Prepare, rig: Rig) -> TimeHistory:
    """``[target.prepare]`` applied to the target file's record."""
    try:
        return prepare(
            history,
            rig_fs=rig.fs if spec.resample else None,
            detrend=spec.detrend,
            band=spec.band,
            taper_seconds=spec.taper,
            dropout=spec.dropout if spec.check else None,
            spike=spec.spike if spec.check else None,
        )
    except ParameterError as exc:
        raise c.error("target", "file", str(exc)) from None
