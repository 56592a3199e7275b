"""The tables that say what a campaign is given: the rig (a bench, the acoustic room or a
factory), the target (a service, lap, acoustic or file target, and how a file is prepared)
and the model (identified on the rig, or read from file), a frozen dataclass per kind. Each
field declares its key once: :mod:`dfid.campaign.spec` makes the schema of them."""

from __future__ import annotations

from dataclasses import dataclass, field

from .. import ident
from ..benches import BENCHES
from ..daq.room import CONFIGURATIONS
from .keys import Key, Table, above_zero, at_least, factory, fraction, key, positive, required

__all__ = [
    "DEFAULT_TAPS",
    "AcousticRig",
    "AcousticTarget",
    "BenchRig",
    "FactoryRig",
    "FileModel",
    "FileTarget",
    "IdentifiedModel",
    "LapTarget",
    "Prepare",
    "ServiceTarget",
]

#: ``[model] taps`` of a rig that is no bench (a bench's is its own).
DEFAULT_TAPS = 1000

_OPTIONS = "Keyword arguments of the factory, or of the bench (e.g. `random_mimo`)."
_RIG_SEED = "Seed of the simulated noise."
_TARGET_SEED = "Seed of the service or lap target."


@dataclass(frozen=True)
class BenchRig(Table):
    """``[rig] bench``: a simulated bench of :data:`dfid.benches.BENCHES`."""

    TABLE, KIND, NAMED = "rig", "bench", "a bench"
    bench: str = required("str", "A bench of `dfid.benches.BENCHES`.", choices=tuple(BENCHES))
    options: dict = key("table", _OPTIONS)
    snr_db: float | None = key(
        "snr",
        "Measurement noise of a simulated bench (dB SNR; `inf`: none, which a sweep's grid "
        "can mix with finite levels).",
        words="none",
    )
    seed: int = key("int", _RIG_SEED, 0, check=at_least(0))


@dataclass(frozen=True)
class AcousticRig(Table):
    """``[rig] acoustic``: the simulated acoustic room of chapter 7."""

    TABLE, KIND, NAMED = "rig", "acoustic", "the acoustic room"
    acoustic: str = required(
        "str",
        "An acoustic-room configuration (speakers × microphones).",
        choices=tuple(CONFIGURATIONS),
    )
    layout: str = key(
        "str", "The acoustic room's layout.", "unshifted", choices=("unshifted", "shifted")
    )
    seed: int = key("int", _RIG_SEED, 0, check=at_least(0))


@dataclass(frozen=True)
class FactoryRig(Table):
    """``[rig] factory``: the user's own rig, made by a function."""

    TABLE, KIND, NAMED = "rig", "factory", "a factory"
    factory: str = required(
        "str",
        "Your own rig: `module:function`, called with `[rig.options]`; a module beside "
        "the TOML file is found there.",
        check=factory,
    )
    options: dict = key("table", _OPTIONS)


@dataclass(frozen=True)
class ServiceTarget(Table):
    """``[target] service``: the bench's service target."""

    TABLE, KIND, NAMED = "target", "service", "a service target"
    service: bool = required("bool", "The bench's service target (`dfid.benches.service_target`).")
    seed: int = key("int", _TARGET_SEED, 0, check=at_least(0))


@dataclass(frozen=True)
class LapTarget(Table):
    """``[target] lap``: a random lap of the bench."""

    TABLE, KIND, NAMED = "target", "lap", "a lap target"
    lap: bool = required(
        "bool",
        "A random lap target nobody tuned for (`dfid.benches.lap_target`), drawn from `seed`.",
    )
    seed: int = key("int", _TARGET_SEED, 0, check=at_least(0))


@dataclass(frozen=True)
class AcousticTarget(Table):
    """``[target] acoustic``: a recording made in the unshifted room."""

    TABLE, KIND, NAMED = "target", "acoustic", "an acoustic target"
    acoustic: str = required(
        "str", "A recording made in the unshifted room.", choices=("sine", "speech")
    )


@dataclass(frozen=True)
class Prepare(Table):
    """``[target.prepare]``: how a target file is made into a target (:mod:`dfid.prepare`)."""

    TABLE = "target.prepare"
    detrend: str = key(
        "str",
        "Remove each channel's mean or drift.",
        "constant",
        choices=("constant", "linear", "none"),
    )
    band: tuple[float, float] | None = key(
        "interval",
        "Zero-phase Butterworth band-pass (Hz), below Nyquist.",
        words="none",
        check=above_zero,
    )
    taper: float | None = key("float", "Fade in and out (s).", words="none", check=positive)
    resample: bool = key(
        "bool",
        "Resample to the rig's rate when the file's differs (a target file at another rate "
        "without a `[target.prepare]` table is refused).",
        True,
    )
    check: bool = key("bool", "Refuse a target with a drop-out or a spike.", True)
    dropout: float = key("float", "Shortest flat run that is a drop-out (s).", 0.1, check=positive)
    spike: float = key(
        "float",
        "Spike threshold, in the channel's typical sample-to-sample steps.",
        10.0,
        check=positive,
    )


@dataclass(frozen=True)
class FileTarget(Table):
    """``[target] file``: a target file, prepared when ``[target.prepare]`` is given."""

    TABLE, KIND, NAMED = "target", "file", "a target file"
    file: str = required(
        "str",
        "A target file in any `dfid.io` format (RPC III, WAV, CSV, NPZ). Named columns are "
        "matched to the rig's outputs by name (reordered; other names are refused), "
        "unnamed ones taken in order; a unit other than the output's is refused.",
    )
    prepare: Prepare | None = field(
        default=None,
        metadata={
            "key": Key(
                "table",
                "Prepare a target file (`dfid.prepare.prepare`): the `[target.prepare]` keys "
                "below.",
            ),
            "table": Prepare,
        },
    )


@dataclass(frozen=True)
class FileModel(Table):
    """``[model] file``: a model read from an NPZ file."""

    TABLE, KIND, NAMED = "model", "file", "a model read from file"
    file: str = required("str", "A model file: NPZ with `taps` (outputs, inputs, taps) and `fs`.")


@dataclass(frozen=True)
class IdentifiedModel(Table):
    """A model identified on the rig before the runs (no ``[model] file``)."""

    TABLE, NAMED = "model", "a model identified on the rig"
    identify: str = key(
        "str", "How to identify the model on the rig.", "lstsq", choices=("lstsq", "lms")
    )
    drive: str | None = key(
        "str", "The identification drive, a `dfid.io` file (needed for a factory rig)."
    )
    taps: int | None = key(
        "int",
        "FIR length.",
        words=f"the bench's ({BENCHES['quarter_car'].taps} for the quarter car), else "
        f"{DEFAULT_TAPS}",
        check=at_least(1),
    )
    noise_floor: float | None = key(
        "float",
        "Measure the rig at rest for this long (s) before identifying, and warn on each "
        "output the identification drive leaves less than 30 dB above that floor, and on "
        "each that held exactly one value at rest (not measuring).",
        words="none",
        check=positive,
    )
    seconds: float | None = key(
        "float",
        "Length of the identification drive (s).",
        words="the bench's; the acoustic room's 40 (`dfid.acoustic.identify_paths`)",
        check=positive,
    )
    seed: int = key("int", "Seed of a bench's identification drive.", 7, check=at_least(0))
    passes: int = key("int", "LMS passes over the identification record.", 20, check=at_least(1))
    safety: float = key(
        "float",
        "LMS step as a fraction of the eq 2.28 bound, in (0, 1] (`dfid.ident.lms`).",
        ident.LMS_SAFETY,
        check=fraction,
    )
    compare: tuple[str, ...] = key(
        "strs",
        "Also identify by these methods, for the report's comparison (not used to drive).",
        (),
        words="none",
        choices=("lstsq", "lms"),
    )
    ridge: float | str = key(
        "ridge",
        'Least-squares ridge relative to the drive\'s energy; `"auto"`: the smallest '
        "that keeps the model's gain where the drive had no energy below its gain where "
        "it had (`dfid.ident.select_ridge`): a noise-free rig keeps the least, a noisy one "
        "gets what its noise needs.",
        ident.CAMPAIGN_RIDGE,
        check=lambda v: None if v == "auto" else at_least(0)(v),
    )
