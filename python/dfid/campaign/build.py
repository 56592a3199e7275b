"""A replication campaign described in TOML: which rig, which target, which model and method,
which limits, how many runs. ``dfid replicate CONFIG.toml`` reads one.

.. code-block:: toml

    [rig]
    bench = "mild_cubic"        # a dfid.benches bench; or
    # acoustic = "SISO"         # an AcousticRoom configuration, with layout = "unshifted"; or
    # factory = "mypkg.rigs:make_rig"   # your own Rig, called with [rig.options]
    snr_db = 40.0               # measurement noise of a simulated bench (optional)
    seed = 1

    [target]
    service = true              # the bench's service target; or
    # lap = true                # a random lap target of the bench, drawn from seed; or
    # acoustic = "speech"       # "sine" or "speech" recorded in the unshifted room; or
    # file = "target.rsp"       # any dfid.io format (RPC III, WAV, CSV, NPZ)

    [model]
    identify = "lstsq"          # "lstsq" or "lms" (with taps, seconds, seed: the length of
                                # the bench's white-pink drive or of each acoustic chirp); or
    # file = "model.npz"        # taps (n_outputs, n_inputs, n_taps) and fs
    taps = 1000

    [method]
    name = "newton"             # newton, pt, eb, time_ilc, freq_ilc; other keys: its options
    refine = true

    [limits]                    # DriveLimits, per channel or for all
    min = -20000.0
    max = 5000.0
    clip = "updates"            # clip the method's proposals; true: every drive; false: none

    [run]
    iterations = 10
    tol_db = -60.0
    # align = true              # align each measurement to the model (default: acoustic)
    # slices = [[5.0, 7.0], [15.0, 20.0]]

    [stop]                      # an optional dfid.metrics.Criterion
    pseudo_damage = 0.1

Paths are relative to the configuration file. Every table and key, with its type, range and
default, is in ``docs/config.md`` (generated from :mod:`dfid.campaign.spec`, which checks a file
before anything is built).
"""

from __future__ import annotations

import importlib
import json
import math
import re
import sys
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .. import acoustic, methods
from ..benches import BENCHES, lap_target, service_target
from ..exceptions import DriveLimitError, FileFormatError, ParameterError, ShapeError
from ..gate import MeasurementGate
from ..io import TimeHistory
from ..io import read as read_history
from ..limits import DriveLimits, ResponseLimits
from ..metrics import Criterion
from ..models import FirModel
from ..prepare import prepare
from ..rig import Rig
from .spec import DEFAULT_TAPS, ConfigError, default, validate

__all__ = ["IDENTIFY", "Config", "dumps", "load"]

#: The identification methods of ``[model] identify`` and ``compare``, by label.
IDENTIFY = {"lstsq": "least squares", "lms": "LMS"}


@dataclass(frozen=True)
class Target:
    """The target :meth:`Config.target` built: the record, and the drive that makes it when
    that is known (a bench's service or lap target)."""

    history: TimeHistory
    drive: np.ndarray | None = None


@dataclass(frozen=True)
class Identified:
    """The model :meth:`Config.model` read or identified, with what identifying it
    measured: the drive played and the response (None for a model read from a file), and
    the models of ``[model] compare`` by label."""

    model: FirModel
    record: tuple[np.ndarray, np.ndarray] | None = None
    compared: dict[str, FirModel] = field(default_factory=dict)


@dataclass
class Config:
    """A parsed campaign configuration, checked against :mod:`dfid.campaign.spec` when made.

    Parameters
    ----------
    raw : dict
        The TOML document.
    base : Path
        The folder relative paths start from.
    source : str
        Where the document came from, for error messages.

    Raises
    ------
    ConfigError
        The document breaks the schema.
    """

    raw: dict
    base: Path
    source: str = "<config>"

    def __post_init__(self) -> None:
        validate(self.raw, self.source)

    def _table(self, name: str) -> dict:
        return self.raw.get(name, {})

    def _error(self, table: str, key: str, message: str) -> ConfigError:
        return ConfigError(self.source, table, key, message)

    def path(self, value: str) -> Path:
        """``value`` relative to the configuration's folder.

        Parameters
        ----------
        value : str
        """
        p = Path(value)
        return p if p.is_absolute() else self.base / p

    @property
    def run_options(self) -> dict:
        """``iterations`` (default 20) and the ``[run]`` keys given, for :func:`dfid.replicate`."""
        run = dict(self._table("run"))
        run.pop("align", None)
        out = {"iterations": run.pop("iterations", default("run", "iterations")), **run}
        if "slices" in out:
            out["slices"] = [tuple(float(t) for t in s) for s in out["slices"]]
        return out

    @property
    def align(self) -> bool:
        """Whether each measurement is aligned to the model's prediction before it drives the
        update (``[run] align``; by default for the acoustic room, whose DAQ starts every
        acquisition after an unknown latency)."""
        return bool(self._table("run").get("align", "acoustic" in self._table("rig")))

    def rig(self) -> Rig:
        """The rig described by ``[rig]``."""
        spec = self._table("rig")
        if "bench" in spec:
            try:
                rig = BENCHES[spec["bench"]].make(**spec.get("options", {}))
            except (TypeError, ParameterError) as exc:
                raise self._error("rig", "options", str(exc)) from None
            if "snr_db" in spec and math.isfinite(spec["snr_db"]):
                rig = rig.with_noise(
                    float(spec["snr_db"]), seed=spec.get("seed", default("rig", "seed"))
                )
            return rig
        if "acoustic" in spec:
            from ..daq import AcousticRoom

            speakers, mics = acoustic.CONFIGURATIONS[spec["acoustic"]]
            return AcousticRoom(
                spec.get("layout", default("rig", "layout")),
                speakers=speakers,
                mics=mics,
                seed=spec.get("seed", default("rig", "seed")),
            )
        module, _, name = spec["factory"].partition(":")
        # A module beside the TOML file comes first, as the user would expect.
        sys.path.insert(0, str(self.base))
        try:
            factory = getattr(importlib.import_module(module), name)
        except (ImportError, AttributeError) as exc:
            raise self._error("rig", "factory", f"cannot load {spec['factory']}: {exc}") from None
        finally:
            sys.path.remove(str(self.base))
        try:
            rig = factory(**spec.get("options", {}))
        except TypeError as exc:
            raise self._error("rig", "options", str(exc)) from None
        if not isinstance(rig, Rig):
            raise self._error("rig", "factory", f"{spec['factory']} did not return a dfid.Rig")
        return rig

    def target(self, rig: Rig) -> Target:
        """The target described by ``[target]``, checked against the rig.

        Parameters
        ----------
        rig : Rig
        """
        spec, kind = self._table("target"), self._table("rig")
        if "service" in spec or "lap" in spec:
            bench = BENCHES[kind["bench"]]
            clean = bench.make(**kind.get("options", {}))  # noise-free: the rig's noise stays
            seed = spec.get("seed", default("target", "seed"))
            if "service" in spec:
                data, drive = service_target(clean, seed=seed, return_drive=True)
            else:
                data, drive = lap_target(clean, seed, return_drive=True)
            return Target(TimeHistory(data, rig.fs, rig.output_names, rig.output_units), drive)
        if "acoustic" in spec:
            from ..daq import AcousticRoom

            speakers, mics = acoustic.CONFIGURATIONS[kind["acoustic"]]
            # Recorded, as in the thesis, in the unshifted layout from known speaker inputs.
            room = AcousticRoom(
                speakers=speakers, mics=mics, seed=kind.get("seed", default("rig", "seed"))
            )
            data, _ = acoustic.record_target(room, spec["acoustic"])
            return Target(TimeHistory(data, rig.fs, rig.output_names, rig.output_units))
        history = read_history(self.path(spec["file"]))
        if "prepare" in spec:
            history = self._prepared(history, spec["prepare"], rig)
        if history.n_channels != rig.n_outputs:
            raise self._error(
                "target",
                "file",
                f"the target has {history.n_channels} channels but the rig has "
                f"{rig.n_outputs} outputs",
            )
        history = self._matched(history, rig)
        if not np.isclose(history.fs, rig.fs, rtol=1e-9):
            hint = (
                "; [target.prepare] resample = true resamples it"
                if "prepare" in spec
                else "; a [target.prepare] table resamples it (resample = true by default)"
            )
            raise self._error(
                "target",
                "file",
                f"the target is sampled at {history.fs:g} Hz, the rig at {rig.fs:g}" + hint,
            )
        return Target(history)

    def _matched(self, history: TimeHistory, rig: Rig) -> TimeHistory:
        """The target's channels in the order of the rig's outputs, matched by name when
        both name their channels (a file's default ``ch1``... and a simulated rig's
        ``y0``... name nothing), and refused when the names or the units disagree."""
        names, units = tuple(rig.output_names), tuple(rig.output_units)
        generic = tuple(f"ch{i + 1}" for i in range(history.n_channels))
        unnamed = tuple(f"y{i}" for i in range(rig.n_outputs))  # a SimulatedRig's default
        if (
            history.names != generic
            and names != unnamed
            and len(set(names)) == len(names) == len(set(history.names))
        ):
            if set(history.names) != set(names):
                raise self._error(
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
                raise self._error(
                    "target",
                    "file",
                    f"its channel {history.names[i]!r} is in {got!r} but the rig's output "
                    f"{names[i]!r} in {want!r}",
                )
        return history

    def _prepared(self, history: TimeHistory, spec: dict, rig: Rig) -> TimeHistory:
        """``[target.prepare]`` applied to the target file's record."""
        value = {
            key: spec.get(key, default("target.prepare", key))
            for key in ("check", "resample", "detrend", "dropout", "spike")
        }
        checked = value["check"]
        try:
            return prepare(
                history,
                rig_fs=rig.fs if value["resample"] else None,
                detrend=value["detrend"],
                band=tuple(spec["band"]) if "band" in spec else None,
                taper_seconds=spec.get("taper"),
                dropout=value["dropout"] if checked else None,
                spike=value["spike"] if checked else None,
            )
        except ParameterError as exc:
            raise self._error("target", "file", str(exc)) from None

    def model(self, rig: Rig, *, progress: bool = False) -> Identified:
        """The model: read from ``[model] file`` or identified on ``rig`` now, with what
        identifying it measured.

        Parameters
        ----------
        rig : Rig
        progress : bool
            A progress bar over the LMS passes (on a terminal).
        """
        from .. import ident

        spec, kind = self._table("model"), self._table("rig")
        if "file" in spec:
            try:
                model = FirModel.read_npz(self.path(spec["file"]))
            except (FileFormatError, ParameterError, ShapeError) as exc:
                raise self._error("model", "file", str(exc)) from None
            if not np.isclose(model.fs, rig.fs, rtol=1e-9):
                raise self._error(
                    "model",
                    "file",
                    f"the model is sampled at {model.fs:g} Hz, the rig at {rig.fs:g}",
                )
            if (model.n_outputs, model.n_inputs) != (rig.n_outputs, rig.n_inputs):
                raise self._error(
                    "model",
                    "file",
                    f"the model is {model.n_outputs}x{model.n_inputs}, the rig "
                    f"{rig.n_outputs}x{rig.n_inputs}",
                )
            return Identified(model)
        how = spec.get("identify", default("model", "identify"))
        taps = spec.get("taps", BENCHES[kind["bench"]].taps if "bench" in kind else DEFAULT_TAPS)
        if "acoustic" in kind:
            paths = (
                acoustic.identify_paths(rig, taps=taps, method=how, seconds=float(spec["seconds"]))
                if "seconds" in spec
                else acoustic.identify_paths(rig, taps=taps, method=how)  # its own length
            )
            return Identified(paths.model, (paths.drive, paths.response))
        if "drive" in spec:
            drive = read_history(self.path(spec["drive"])).data
            what, fix = f"[model] drive {spec['drive']}", "bring the file within them"
        else:
            bench = BENCHES[kind["bench"]]
            seconds = float(spec.get("seconds", bench.seconds))
            drive = bench.drive(rig, seconds, spec.get("seed", default("model", "seed")))
            what = f"the {kind['bench']} bench's identification drive"
            fix = "give [model] drive, a file within them"
        self._check_drive(rig, drive, what, fix)
        floor = None
        if "noise_floor" in spec:
            floor = ident.noise_floor(rig, spec["noise_floor"])
        gate = self.gate()
        if gate is None:
            response = rig.run(drive)
        else:
            response, _ = gate.acquire(rig, drive, what="the identification")
        if floor is not None:
            floor.check(response, names=rig.output_names)  # warns per output near the floor

        def identify(how: str) -> FirModel:
            if how == "lstsq":
                ridge = spec.get("ridge", default("model", "ridge"))
                return ident.lstsq(drive, response, taps, fs=rig.fs, ridge=ridge)
            return ident.lms(
                drive,
                response,
                taps,
                fs=rig.fs,
                passes=spec.get("passes", default("model", "passes")),
                safety=spec.get("safety", default("model", "safety")),
                progress=progress,
            )

        compared = {IDENTIFY[how]: identify(how) for how in spec.get("compare", [])}
        return Identified(identify(how), (drive, response), compared)

    def method(self, model: FirModel) -> methods.Method:
        """The method of ``[method]`` over ``model``, with its options.

        Parameters
        ----------
        model : FirModel
        """
        spec = dict(self._table("method"))
        name = spec.pop("name", default("method", "name"))
        if name == "eb":
            spec.setdefault("progress", True)  # drawn on a terminal only
        try:
            return methods.build(name, model, **spec)
        except ParameterError as exc:
            raise self._error("method", "", str(exc)) from None

    def drive_limits(self, rig: Rig) -> list[tuple[str, DriveLimits]]:
        """Every set of limits a drive played on ``rig`` must keep, each with whose it is:
        the rig's own (its ``limits``) and ``[limits]``, whose lists are checked against the
        rig's inputs.

        Parameters
        ----------
        rig : Rig
        """
        configured, _ = self.limits()
        if configured is not None:
            self._fits("limits", configured, rig.n_inputs, "inputs")
        owned = [("the rig's", getattr(rig, "limits", None)), ("[limits]", configured)]
        return [(whose, limits) for whose, limits in owned if limits is not None]

    def _check_drive(self, rig: Rig, drive: np.ndarray, what: str, fix: str) -> None:
        """Raise :class:`DriveLimitError` before ``drive`` (``what``) is played if it breaks
        any of :meth:`drive_limits`; ``fix`` says what to do."""
        for whose, limits in self.drive_limits(rig):
            found = limits.violations(drive, rig.fs)
            if found:
                raise DriveLimitError(
                    f"{self.source}: {what} exceeds {whose} limits and was not played: "
                    + "; ".join(str(v) for v in found)
                    + f" ({fix})"
                )

    def limits(self) -> tuple[DriveLimits | None, bool]:
        """``[limits]`` as DriveLimits (None if absent) and whether to clip."""
        spec = dict(self._table("limits"))
        clip = spec.pop("clip", default("limits", "clip"))
        try:
            return (DriveLimits(**spec) if spec else None), clip
        except ParameterError as exc:
            raise self._error("limits", "", str(exc)) from None

    def gate(self) -> MeasurementGate | None:
        """``[gate]`` as the MeasurementGate every measurement passes, or None (``check =
        false``)."""
        spec = dict(self._table("gate"))
        if not spec.pop("check", default("gate", "check")):
            return None
        try:
            return MeasurementGate(**spec)
        except ParameterError as exc:
            raise self._error("gate", "", str(exc)) from None

    def response_limits(self, rig: Rig | None = None) -> ResponseLimits | None:
        """``[response_limits]`` as ResponseLimits, or None; with ``rig``, its lists are
        checked against the rig's outputs.

        Parameters
        ----------
        rig : Rig, optional
        """
        spec = self._table("response_limits")
        if not spec:
            return None
        try:
            limits = ResponseLimits(**spec)
        except ParameterError as exc:
            raise self._error("response_limits", "", str(exc)) from None
        if rig is not None:
            self._fits("response_limits", limits, rig.n_outputs, "outputs")
        return limits

    def _fits(
        self, table: str, limits: DriveLimits | ResponseLimits, count: int, side: str
    ) -> None:
        """Raise this file's error on ``[table]`` unless every list of ``limits`` holds one
        value or one per channel of the rig's ``count`` ``side``."""
        try:
            limits.check_channels(count)
        except ShapeError as exc:
            raise self._error(table, "", f"{exc}: the rig has {count} {side}") from None

    def criterion(self) -> Criterion | None:
        """``[stop]`` as a Criterion, or None."""
        spec = self._table("stop")
        if not spec:
            return None
        options: dict = {k: (tuple(v) if k == "band" else v) for k, v in spec.items()}
        return Criterion(**options)


def load(path: str | Path) -> Config:
    """Read and check a campaign configuration (TOML).

    Parameters
    ----------
    path : path

    Returns
    -------
    Config

    Raises
    ------
    ConfigError
        Not a readable TOML file, or it breaks the schema (:mod:`dfid.campaign.spec`).
    """
    path = Path(path)
    try:
        text = path.read_text()
    except IsADirectoryError:
        raise ConfigError(str(path), "", "", "is a folder, not a TOML file") from None
    except FileNotFoundError:
        raise ConfigError(str(path), "", "", "no such file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(str(path), "", "", f"cannot be read: {exc}") from None
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(str(path), "", "", f"not valid TOML ({exc})") from None
    return Config(raw, path.resolve().parent, str(path))


def _key(k: str) -> str:
    return k if re.fullmatch(r"[A-Za-z0-9_-]+", k) else json.dumps(k)


def _value(v: object) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        return ("inf" if v > 0 else "-inf") if math.isinf(v) else repr(v)
    if isinstance(v, int):
        return str(v)
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)  # a JSON string is a TOML basic string
    if isinstance(v, list):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{_key(k)} = {_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(f"{type(v).__name__} has no TOML form")


def dumps(raw: dict) -> str:
    """A campaign (tables of keys; a table value such as ``[target.prepare]`` or
    ``[rig.options]`` as a sub-table) as the TOML that :func:`load` reads back equal.

    Parameters
    ----------
    raw : dict
    """
    lines: list[str] = []
    for table, keys in raw.items():
        lines += ["", f"[{_key(table)}]"]
        nested = {k: v for k, v in keys.items() if isinstance(v, dict)}
        lines += [f"{_key(k)} = {_value(v)}" for k, v in keys.items() if k not in nested]
        for k, sub in nested.items():
            lines += ["", f"[{_key(table)}.{_key(k)}]"]
            lines += [f"{_key(name)} = {_value(v)}" for name, v in sub.items()]
    return "\n".join(lines).lstrip() + "\n"
