"""What a campaign names, built from its :class:`~dfid.campaign.spec.Campaign`: the rig,
the target, the model, the method, the one set of drive limits, the measurement gate, the
response limits and the stop criterion. There is one builder per kind; the acoustic room's
are in :mod:`dfid.campaign.room`, the one module of the wing that imports
:mod:`dfid.acoustic`. Nothing here changes the campaign: each builder returns a value.

Every table and key, with its type, range and default, is in ``docs/config.md``.
"""

from __future__ import annotations

import importlib
import math
import sys
from dataclasses import dataclass, field

import numpy as np

from .. import ident, methods
from ..benches import BENCHES, lap_target, service_target
from ..exceptions import DriveLimitError, FileFormatError, ParameterError, ShapeError
from ..gate import MeasurementGate
from ..io import TimeHistory
from ..limits import DriveLimits, ResponseLimits, intersect
from ..metrics import Criterion
from ..models import FirModel
from ..rig import Rig
from . import room
from .inputs import (
    DEFAULT_TAPS,
    AcousticRig,
    AcousticTarget,
    BenchRig,
    FactoryRig,
    FileModel,
    FileTarget,
    LapTarget,
    ServiceTarget,
)
from .spec import Campaign
from .target_file import read_file, read_target

__all__ = [
    "IDENTIFY",
    "Built",
    "Identified",
    "Target",
    "aligned",
    "built",
    "criterion",
    "gate",
    "initial_drive",
    "limits",
    "method",
    "model",
    "model_taps",
    "response_limits",
    "rig",
    "run_options",
    "target",
]

#: The identification methods of ``[model] identify`` and ``compare``, by label.
IDENTIFY = {"lstsq": "least squares", "lms": "LMS"}


@dataclass(frozen=True)
class Target:
    """The target :func:`target` built.

    Parameters
    ----------
    history : TimeHistory
        The record.
    drive : ndarray, optional
        The drive that makes it, when that is known (a bench's service or lap target).
    """

    history: TimeHistory
    drive: np.ndarray | None = None


@dataclass(frozen=True)
class Identified:
    """The model :func:`model` read or identified, with what identifying it measured.

    Parameters
    ----------
    model : FirModel
    record : (ndarray, ndarray), optional
        The drive played and the response (None for a model read from a file).
    compared : dict of str to FirModel
        The models of ``[model] compare``, by label.
    """

    model: FirModel
    record: tuple[np.ndarray, np.ndarray] | None = None
    compared: dict[str, FirModel] = field(default_factory=dict)


@dataclass(frozen=True)
class Built:
    """What a campaign's runs are made with, built once.

    Parameters
    ----------
    rig : Rig
    method : Method
        Over the session's model, not yet started.
    limits : DriveLimits, optional
        The one set of drive limits: the rig's and ``[limits]``, joined (:func:`limits`).
    """

    rig: Rig
    method: methods.Method
    limits: DriveLimits | None


def rig(c: Campaign) -> Rig:
    """The rig of ``[rig]``.

    Parameters
    ----------
    c : Campaign
    """
    if isinstance(c.rig, BenchRig):
        return _bench_rig(c, c.rig)
    if isinstance(c.rig, AcousticRig):
        return room.rig(c.rig)
    return _factory_rig(c, c.rig)


def _bench_rig(c: Campaign, spec: BenchRig) -> Rig:
    try:
        made = BENCHES[spec.bench].make(**spec.options)
    except (TypeError, ParameterError) as exc:
        raise c.error("rig", "options", str(exc)) from None
    if spec.snr_db is not None and math.isfinite(spec.snr_db):
        made = made.with_noise(float(spec.snr_db), seed=spec.seed)
    return made


def _factory_rig(c: Campaign, spec: FactoryRig) -> Rig:
    module, _, name = spec.factory.partition(":")
    # A module beside the TOML file comes first, as the user would expect.
    sys.path.insert(0, str(c.base))
    try:
        make = getattr(importlib.import_module(module), name)
    except (ImportError, AttributeError) as exc:
        raise c.error("rig", "factory", f"cannot load {spec.factory}: {exc}") from None
    finally:
        sys.path.remove(str(c.base))
    try:
        made = make(**spec.options)
    except TypeError as exc:
        raise c.error("rig", "options", str(exc)) from None
    if not isinstance(made, Rig):
        raise c.error("rig", "factory", f"{spec.factory} did not return a dfid.Rig")
    return made


def target(c: Campaign, rig: Rig) -> Target:
    """The target of ``[target]``, checked against the rig.

    Parameters
    ----------
    c : Campaign
    rig : Rig
    """
    spec = c.target
    if isinstance(spec, (ServiceTarget, LapTarget)):
        assert isinstance(c.rig, BenchRig)  # the spec's rule
        clean = BENCHES[c.rig.bench].make(**c.rig.options)  # noise-free: the rig's noise stays
        if isinstance(spec, ServiceTarget):
            data, drive = service_target(clean, seed=spec.seed, return_drive=True)
        else:
            data, drive = lap_target(clean, spec.seed, return_drive=True)
        return Target(TimeHistory(data, rig.fs, rig.output_names, rig.output_units), drive)
    if isinstance(spec, AcousticTarget):
        assert isinstance(c.rig, AcousticRig)
        data = room.target(c.rig, spec)
        return Target(TimeHistory(data, rig.fs, rig.output_names, rig.output_units))
    assert isinstance(spec, FileTarget)
    return Target(read_target(c, spec, rig))


def model(c: Campaign, rig: Rig, *, progress: bool = False) -> Identified:
    """The model: read from ``[model] file`` or identified on ``rig`` now, with what
    identifying it measured.

    Parameters
    ----------
    c : Campaign
    rig : Rig
    progress : bool
        A progress bar over the LMS passes (on a terminal).
    """
    spec = c.model
    if isinstance(spec, FileModel):
        return Identified(_file_model(c, spec, rig))
    taps = model_taps(c, rig)
    if isinstance(c.rig, AcousticRig):
        found, drive, response = room.model(rig, spec, taps)
        return Identified(found, (drive, response))
    if spec.drive is not None:
        drive = read_file(c, "model", "drive", spec.drive).data
        what, fix = f"[model] drive {spec.drive}", "bring the file within them"
    else:
        assert isinstance(c.rig, BenchRig)  # a factory rig needs [model] drive or file
        bench = BENCHES[c.rig.bench]
        seconds = bench.seconds if spec.seconds is None else float(spec.seconds)
        drive = bench.drive(rig, seconds, spec.seed)
        what = f"the {c.rig.bench} bench's identification drive"
        fix = "give [model] drive, a file within them"
    _check_drive(c, rig, drive, what, fix)
    floor = None if spec.noise_floor is None else ident.noise_floor(rig, spec.noise_floor)
    checks = gate(c)
    if checks is None:
        response = rig.run(drive)
    else:
        response, _ = checks.acquire(rig, drive, what="the identification")
    if floor is not None:
        floor.check(response, names=rig.output_names)  # warns per output near the floor

    def identify(how: str) -> FirModel:
        if how == "lstsq":
            return ident.lstsq(drive, response, taps, fs=rig.fs, ridge=spec.ridge)
        return ident.lms(
            drive,
            response,
            taps,
            fs=rig.fs,
            passes=spec.passes,
            safety=spec.safety,
            progress=progress,
        )

    compared = {IDENTIFY[how]: identify(how) for how in spec.compare}
    return Identified(identify(spec.identify), (drive, response), compared)


def model_taps(c: Campaign, rig: Rig) -> int:
    """The model's length in taps: the model file's, ``[model] taps``, or the default (the
    bench's, else :data:`~dfid.campaign.inputs.DEFAULT_TAPS`).

    Parameters
    ----------
    c : Campaign
    rig : Rig
    """
    spec = c.model
    if isinstance(spec, FileModel):
        return _file_model(c, spec, rig).n_taps
    if spec.taps is not None:
        return int(spec.taps)
    return BENCHES[c.rig.bench].taps if isinstance(c.rig, BenchRig) else DEFAULT_TAPS


def _file_model(c: Campaign, spec: FileModel, rig: Rig) -> FirModel:
    try:
        found = FirModel.read_npz(c.path(spec.file))
    except (FileFormatError, ParameterError, ShapeError) as exc:
        raise c.error("model", "file", str(exc)) from None
    if not np.isclose(found.fs, rig.fs, rtol=1e-9):
        raise c.error(
            "model", "file", f"the model is sampled at {found.fs:g} Hz, the rig at {rig.fs:g}"
        )
    if (found.n_outputs, found.n_inputs) != (rig.n_outputs, rig.n_inputs):
        raise c.error(
            "model",
            "file",
            f"the model is {found.n_outputs}x{found.n_inputs}, the rig "
            f"{rig.n_outputs}x{rig.n_inputs}",
        )
    return found


def method(c: Campaign, over: FirModel) -> methods.Method:
    """The method of ``[method]`` over the model ``over``, with its options.

    Parameters
    ----------
    c : Campaign
    over : FirModel
    """
    options = dict(c.method.options)
    if c.method.name == "eb":
        options.setdefault("progress", True)  # drawn on a terminal only
    try:
        return methods.build(c.method.name, over, **options)
    except ParameterError as exc:
        raise c.error("method", "", str(exc)) from None


def _owned_limits(c: Campaign, rig: Rig) -> list[tuple[str, DriveLimits]]:
    """Every set of limits a drive played on ``rig`` must keep, each with whose it is: the
    rig's own and ``[limits]``, whose lists are checked against the rig's inputs."""
    given = c.limits.values("clip")
    configured = None
    if given:
        try:
            configured = DriveLimits(**given)
        except ParameterError as exc:
            raise c.error("limits", "", str(exc)) from None
        _fits(c, "limits", configured, rig.n_inputs, "inputs")
    owned = [("the rig's", getattr(rig, "limits", None)), ("[limits]", configured)]
    return [(whose, lim) for whose, lim in owned if lim is not None]


def limits(c: Campaign, rig: Rig) -> DriveLimits | None:
    """The one set of limits every drive played on ``rig`` keeps: the rig's own and
    ``[limits]``, whichever is tighter on each channel (None: neither has any).

    Parameters
    ----------
    c : Campaign
    rig : Rig

    Raises
    ------
    ConfigError
        ``[limits]`` has a list of another length than the rig's inputs, or leaves no room
        within the rig's own.
    """
    owned = [lim for _, lim in _owned_limits(c, rig)]
    try:
        return intersect(*owned, channels=rig.n_inputs)
    except ParameterError as exc:
        raise c.error("limits", "", f"{exc} (the rig's own against these)") from None


def _check_drive(c: Campaign, rig: Rig, drive: np.ndarray, what: str, fix: str) -> None:
    """Raise :class:`DriveLimitError` before ``drive`` (``what``) is played if it breaks
    any set of limits; ``fix`` says what to do."""
    for whose, lim in _owned_limits(c, rig):
        found = lim.violations(drive, rig.fs)
        if found:
            raise DriveLimitError(
                f"{c.source}: {what} exceeds {whose} limits and was not played: "
                + "; ".join(str(v) for v in found)
                + f" ({fix})"
            )


def initial_drive(c: Campaign, rig: Rig, target: TimeHistory) -> np.ndarray | None:
    """``[run] drive``: the drive run 0 plays, or None for zeros.

    Parameters
    ----------
    c : Campaign
    rig : Rig
    target : TimeHistory
        The campaign's target, whose length the drive must have.

    Raises
    ------
    ConfigError
        On ``[run] drive``: the file is missing or unreadable, or its channels, units, rate
        or length do not fit the rig and the target.
    DriveLimitError
        It breaks the rig's limits or ``[limits]`` (nothing is played).
    """
    if c.run.drive is None:
        return None
    history = read_file(c, "run", "drive", c.run.drive)
    if history.n_channels != rig.n_inputs:
        raise c.error(
            "run",
            "drive",
            f"the drive has {history.n_channels} channels but the rig has {rig.n_inputs} inputs",
        )
    for name, got, want in zip(history.names, history.units, rig.input_units, strict=True):
        if got and want and got != want:
            raise c.error(
                "run", "drive", f"its channel {name!r} is in {got!r}, the rig's input in {want!r}"
            )
    if not np.isclose(history.fs, rig.fs, rtol=1e-9):
        raise c.error(
            "run", "drive", f"the drive is sampled at {history.fs:g} Hz, the rig at {rig.fs:g}"
        )
    if len(history.data) != len(target.data):
        raise c.error(
            "run",
            "drive",
            f"the drive has {len(history.data)} samples, the target {len(target.data)}",
        )
    _check_drive(c, rig, history.data, f"[run] drive {c.run.drive}", "bring the file within them")
    return history.data


def gate(c: Campaign) -> MeasurementGate | None:
    """``[gate]`` as the MeasurementGate every measurement passes, or None (``check =
    false``).

    Parameters
    ----------
    c : Campaign
    """
    if not c.gate.check:
        return None
    try:
        return MeasurementGate(**c.gate.values("check"))
    except ParameterError as exc:
        raise c.error("gate", "", str(exc)) from None


def response_limits(c: Campaign, rig: Rig | None = None) -> ResponseLimits | None:
    """``[response_limits]`` as ResponseLimits, or None; with ``rig``, its lists are
    checked against the rig's outputs.

    Parameters
    ----------
    c : Campaign
    rig : Rig, optional
    """
    given = c.response_limits.values()
    if not given:
        return None
    try:
        found = ResponseLimits(**given)
    except ParameterError as exc:
        raise c.error("response_limits", "", str(exc)) from None
    if rig is not None:
        _fits(c, "response_limits", found, rig.n_outputs, "outputs")
    return found


def _fits(
    c: Campaign, table: str, found: DriveLimits | ResponseLimits, count: int, side: str
) -> None:
    try:
        found.check_channels(count)
    except ShapeError as exc:
        raise c.error(table, "", f"{exc}: the rig has {count} {side}") from None


def criterion(c: Campaign) -> Criterion | None:
    """``[stop]`` as a Criterion, or None when the table gives no bound.

    Parameters
    ----------
    c : Campaign
    """
    given = c.stop.values()
    return Criterion(**given) if set(given) - c.stop.MEASURES else None


def run_options(c: Campaign) -> dict:
    """``[run]``'s keys for :func:`dfid.replicate` (all but ``iterations`` and ``align``).

    Parameters
    ----------
    c : Campaign
    """
    r = c.run
    return {
        "tol_db": r.tol_db,
        "slices": r.slices,
        "relax": r.relax,
        "ramp": (r.ramp,) if isinstance(r.ramp, (int, float)) else r.ramp,
        "relax_tol": r.relax_tol,
    }


def aligned(c: Campaign, played: Rig, over: FirModel) -> Rig:
    """``played``, aligning each measurement to ``over``'s prediction when ``[run] align``
    says so (by default for the acoustic room, whose DAQ starts every acquisition after an
    unknown latency).

    Parameters
    ----------
    c : Campaign
    played : Rig
    over : FirModel
    """
    align = isinstance(c.rig, AcousticRig) if c.run.align is None else c.run.align
    return room.aligned(played, over) if align else played


def built(c: Campaign, session_model: FirModel, played: Rig | None = None) -> Built:
    """The rig (``played``, or a new one), the method over the session's model and the
    drive limits, for the runs.

    Parameters
    ----------
    c : Campaign
    session_model : FirModel
    played : Rig, optional
    """
    made = rig(c) if played is None else played
    return Built(made, method(c, session_model), limits(c, made))
