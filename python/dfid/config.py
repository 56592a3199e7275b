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
    # acoustic = "speech"       # "sine" or "speech" recorded in the unshifted room; or
    # file = "target.rsp"       # any dfid.io format (RPC III, WAV, CSV, NPZ)

    [model]
    identify = "lstsq"          # "lstsq" or "lms" (with taps, seconds, seed: the length of
                                # the bench's white-pink drive or of each acoustic chirp); or
    # file = "model.npz"        # taps (n_outputs, n_inputs, n_taps) and fs
    taps = 1000

    [method]
    name = "newton"             # pt, eb, newton, time_ilc; other keys are its options
    refine = true

    [limits]                    # DriveLimits, per channel or for all
    min = -20000.0
    max = 5000.0
    clip = false

    [run]
    iterations = 10
    tol_db = -60.0
    # align = true              # align each measurement to the model (default: acoustic)
    # slices = [[5.0, 7.0], [15.0, 20.0]]

    [stop]                      # an optional dfid.metrics.Criterion
    pseudo_damage = 0.1

Paths are relative to the configuration file.
"""

from __future__ import annotations

import importlib
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import acoustic, benches, ident, seven_post
from .exceptions import ParameterError
from .ident import FirModel
from .io import TimeHistory
from .io import read as read_history
from .limits import DriveLimits
from .metrics import Criterion
from .rig import Rig

__all__ = ["BENCHES", "METHODS", "Config", "load"]

BENCHES = {
    "linear": benches.linear,
    "piecewise_linear": benches.piecewise_linear,
    "mild_cubic": benches.mild_cubic,
    "harsh_cubic": benches.harsh_cubic,
    "quarter_car": benches.quarter_car,
    "seven_post": benches.seven_post,
}
_SECTIONS = {"rig", "target", "model", "method", "limits", "run", "stop"}


def _methods():
    from .methods import EBPTFxLMS, NewtonILC, PTFxLMS, TimeILC

    return {"pt": PTFxLMS, "eb": EBPTFxLMS, "newton": NewtonILC, "time_ilc": TimeILC}


METHODS = ("pt", "eb", "newton", "time_ilc")


def _table(raw: dict, name: str) -> dict:
    value = raw.get(name, {})
    if not isinstance(value, dict):
        raise ParameterError(f"[{name}] must be a table")
    return value


@dataclass
class Config:
    """A parsed campaign configuration.

    Parameters
    ----------
    raw : dict
        The TOML document.
    base : Path
        The folder relative paths start from.
    identification : (ndarray, ndarray), optional
        Set by :meth:`model` when it identifies: the drive played and the response measured.
    """

    raw: dict
    base: Path
    identification: tuple[np.ndarray, np.ndarray] | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        unknown = set(self.raw) - _SECTIONS
        if unknown:
            raise ParameterError(f"unknown sections {sorted(unknown)}; known: {sorted(_SECTIONS)}")
        rig = _table(self.raw, "rig")
        kinds = [k for k in ("bench", "acoustic", "factory") if k in rig]
        if len(kinds) != 1:
            raise ParameterError("[rig] needs exactly one of bench, acoustic, factory")
        if "bench" in rig and rig["bench"] not in BENCHES:
            raise ParameterError(f"unknown bench {rig['bench']!r}; choose from {sorted(BENCHES)}")
        method = _table(self.raw, "method")
        if method.get("name") == "freq_ilc":
            raise ParameterError("freq_ilc needs an H1 estimate of the rig; use it from Python")
        if method.get("name") not in METHODS:
            raise ParameterError(f"[method] name must be one of {list(METHODS)}")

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
        """``iterations``, ``tol_db``, ``slices``, ``relax_tol`` as given."""
        run = _table(self.raw, "run")
        unknown = set(run) - {"iterations", "tol_db", "slices", "relax_tol", "relax", "align"}
        if unknown:
            raise ParameterError(f"unknown [run] keys {sorted(unknown)}")
        out = {"iterations": int(run.get("iterations", 20))}
        for key in ("tol_db", "relax_tol", "relax"):
            if key in run:
                out[key] = run[key]
        if "slices" in run:
            out["slices"] = [tuple(float(t) for t in s) for s in run["slices"]]
        return out

    @property
    def align(self) -> bool:
        """Whether each measurement is aligned to the model's prediction before it drives the
        update (``[run] align``; by default for the acoustic room, whose DAQ starts every
        acquisition after an unknown latency)."""
        return bool(_table(self.raw, "run").get("align", "acoustic" in _table(self.raw, "rig")))

    def rig(self) -> Rig:
        """The rig described by ``[rig]``."""
        spec = dict(_table(self.raw, "rig"))
        if "bench" in spec:
            rig = BENCHES[spec["bench"]]()
            if "snr_db" in spec:
                rig = rig.with_noise(float(spec["snr_db"]), seed=spec.get("seed"))
            return rig
        if "acoustic" in spec:
            from .daq import AcousticRoom

            config = spec["acoustic"]
            if config not in acoustic.CONFIGURATIONS:
                raise ParameterError(f"acoustic must be one of {list(acoustic.CONFIGURATIONS)}")
            speakers, mics = acoustic.CONFIGURATIONS[config]
            return AcousticRoom(
                spec.get("layout", "unshifted"),
                speakers=speakers,
                mics=mics,
                seed=spec.get("seed", 0),
            )
        module, _, name = str(spec["factory"]).partition(":")
        if not name:
            raise ParameterError("factory must read 'module:function'")
        try:
            factory = getattr(importlib.import_module(module), name)
        except (ImportError, AttributeError) as exc:
            raise ParameterError(f"cannot load the rig factory {spec['factory']}: {exc}") from exc
        rig = factory(**_table(spec, "options"))
        if not isinstance(rig, Rig):
            raise ParameterError(f"{spec['factory']} did not return a dfid.Rig")
        return rig

    def target(self, rig: Rig) -> TimeHistory:
        """The target described by ``[target]``, checked against the rig.

        Parameters
        ----------
        rig : Rig
        """
        spec = _table(self.raw, "target")
        if spec.get("service"):
            bench = _table(self.raw, "rig").get("bench")
            if bench is None:
                raise ParameterError("service = true needs a bench rig")
            clean = BENCHES[bench]()  # noise-free, so the noisy rig's acquisitions are untouched
            return TimeHistory(
                benches.service_target(clean, seed=int(spec.get("seed", 0))),
                rig.fs,
                rig.output_names,
                rig.output_units,
            )
        if spec.get("acoustic"):
            from .daq import AcousticRoom

            kind = _table(self.raw, "rig")
            if "acoustic" not in kind:
                raise ParameterError("an acoustic target needs an acoustic rig")
            speakers, mics = acoustic.CONFIGURATIONS[kind["acoustic"]]
            # Recorded, as in the thesis, in the unshifted layout from known speaker inputs.
            room = AcousticRoom(speakers=speakers, mics=mics, seed=kind.get("seed", 0))
            data, _ = acoustic.record_target(room, str(spec["acoustic"]))
            return TimeHistory(data, rig.fs, rig.output_names, rig.output_units)
        if "file" not in spec:
            raise ParameterError(
                "[target] needs file, service = true or acoustic = 'sine'|'speech'"
            )
        history = read_history(self.path(spec["file"]))
        if history.n_channels != rig.n_outputs:
            raise ParameterError(
                f"the target has {history.n_channels} channels but the rig has {rig.n_outputs} "
                "outputs"
            )
        if not np.isclose(history.fs, rig.fs, rtol=1e-9):
            raise ParameterError(f"the target is sampled at {history.fs} Hz, the rig at {rig.fs}")
        return history

    def model(self, rig: Rig, *, progress: bool = False) -> FirModel:
        """The model: read from ``[model] file`` or identified on ``rig`` now.

        Parameters
        ----------
        rig : Rig
        progress : bool
            A progress bar over the LMS passes (on a terminal).
        """
        spec = _table(self.raw, "model")
        if "file" in spec:
            with np.load(self.path(spec["file"]), allow_pickle=False) as z:
                model = FirModel(z["taps"], float(z["fs"]))
            if (model.n_outputs, model.n_inputs) != (rig.n_outputs, rig.n_inputs):
                raise ParameterError(
                    f"the model is {model.n_outputs}x{model.n_inputs}, the rig "
                    f"{rig.n_outputs}x{rig.n_inputs}"
                )
            return model
        how = spec.get("identify", "lstsq")
        if how not in ("lstsq", "lms"):
            raise ParameterError("[model] identify must be 'lstsq' or 'lms'")
        taps = int(spec.get("taps", 1000))
        kind = _table(self.raw, "rig")
        if "acoustic" in kind:
            seconds = float(spec.get("seconds", 40.0))
            paths = acoustic.identify_paths(rig, taps=taps, method=how, seconds=seconds)
            self.identification = (paths.drive, paths.response)
            return paths.model
        if "drive" in spec:
            drive = read_history(self.path(spec["drive"])).data
        elif "bench" in kind:
            drive = _bench_drive(
                kind["bench"], rig.fs, spec.get("seconds"), int(spec.get("seed", 7))
            )
        else:
            raise ParameterError("[model] for a factory rig needs file or drive")
        response = rig.run(drive)
        self.identification = (drive, response)
        if how == "lstsq":
            # The 7-post's drive is band-limited: the taps above 40 Hz need a real ridge.
            ridge = 1e-4 if kind.get("bench") == "seven_post" else 1e-9
            return ident.lstsq(drive, response, taps, fs=rig.fs, ridge=ridge)
        passes = int(spec.get("passes", 20))
        return ident.lms(drive, response, taps, fs=rig.fs, passes=passes, progress=progress)

    def method(self, model: FirModel):
        """The method of ``[method]`` over ``model``, with its options.

        Parameters
        ----------
        model : FirModel
        """
        spec = dict(_table(self.raw, "method"))
        name = spec.pop("name")
        cls = _methods()[name]
        if name == "time_ilc":
            taps = int(spec.pop("taps", 3 * model.n_taps))
            delay = int(spec.pop("delay", model.n_taps))
            return cls(ident.lstsq_inverse(model, taps, delay), delay, **spec)
        if name == "eb":
            spec.setdefault("progress", True)  # drawn on a terminal only
        try:
            return cls(model, **spec)
        except TypeError as exc:
            raise ParameterError(f"[method] {name}: {exc}") from None

    def limits(self) -> tuple[DriveLimits | None, bool]:
        """``[limits]`` as DriveLimits (None if absent) and whether to clip."""
        spec = dict(_table(self.raw, "limits"))
        clip = bool(spec.pop("clip", False))
        unknown = set(spec) - {"min", "max", "max_rate", "max_rms"}
        if unknown:
            raise ParameterError(f"unknown [limits] keys {sorted(unknown)}")
        return (DriveLimits(**spec) if spec else None), clip

    def criterion(self) -> Criterion | None:
        """``[stop]`` as a Criterion, or None."""
        spec = _table(self.raw, "stop")
        if not spec:
            return None
        try:
            return Criterion(**{k: (tuple(v) if k == "band" else v) for k, v in spec.items()})
        except TypeError as exc:
            raise ParameterError(f"[stop]: {exc}") from None


def _bench_drive(bench: str, fs: float, seconds: float | None, seed: int) -> np.ndarray:
    """The identification drive a bench is meant for: the SISO benches' white-pink force
    about their preload (25 s), the quarter car's actuator force and road displacement,
    white-pink from 2 to 50 Hz (60 s), or the 7-post's band-limited noise at 30 % of its
    limits (120 s)."""
    from .signals import white_pink_noise

    if bench == "seven_post":
        return seven_post.identification_drive(120.0 if seconds is None else float(seconds), seed)
    if bench == "quarter_car":
        t = 60.0 if seconds is None else float(seconds)
        return np.column_stack(
            [
                1500.0 * white_pink_noise(t, fs, f1=2.0, f2=50.0, seed=seed)[:, 0],
                0.01 * white_pink_noise(t, fs, f1=2.0, f2=50.0, seed=seed + 1)[:, 0],
            ]
        )
    from .demo import identification_drive

    return identification_drive(fs, 25.0 if seconds is None else float(seconds), seed)


def load(path: str | Path) -> Config:
    """Read a campaign configuration (TOML).

    Parameters
    ----------
    path : path

    Returns
    -------
    Config
    """
    path = Path(path)
    try:
        raw = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise ParameterError(f"{path}: not valid TOML ({exc})") from None
    return Config(raw, path.resolve().parent)
