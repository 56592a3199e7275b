"""The tables that say how a campaign goes: the method, the drive's and the response's
limits, the measurement gate, the budget of runs and the stop criterion, a frozen dataclass
each. Each field declares its key once: :mod:`dfid.campaign.spec` makes the schema of
them."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

from .. import methods
from ..gate import DEFAULT_GATE
from .keys import Table, at_least, band, fraction, key, negative, positive, ramp_levels

__all__ = ["Gate", "Limits", "Method", "ResponseBounds", "Run", "Stop"]


@dataclass(frozen=True)
class Method(Table):
    """``[method]``: the method's name; the table's other keys are its options.

    Parameters
    ----------
    name : str
    options : dict
        The method's options (checked against :func:`dfid.methods.options`).
    """

    TABLE = "method"
    name: str = key(
        "str",
        "The method; its options are the table's other keys.",
        "newton",
        choices=tuple(methods.METHODS),
    )
    options: dict = field(default_factory=dict)


@dataclass(frozen=True)
class Limits(Table):
    """``[limits]``: the drive's limits (:class:`dfid.DriveLimits`) and how they hold."""

    TABLE, AMENDABLE = "limits", True
    min: float | tuple[float, ...] | None = key(
        "floats",
        "Lowest drive, in the drive's unit (per channel or for all). The rig's own "
        "limits hold as well: a drive keeps both, whichever is tighter on a channel.",
        words="none",
    )
    max: float | tuple[float, ...] | None = key("floats", "Highest drive.", words="none")
    max_rate: float | tuple[float, ...] | None = key(
        "floats", "Largest slew rate (unit/s).", words="none", check=positive
    )
    max_rms: float | tuple[float, ...] | None = key(
        "floats", "Largest RMS over the record.", words="none", check=positive
    )
    clip: bool | str = key(
        "switch",
        "`updates`: clip the method's proposals over the limits (recorded per run, the "
        "first warns) and refuse an initial drive over them; `true`: clip every drive; "
        "`false`: stop the campaign on any drive over them.",
        "updates",
        choices=("updates",),
    )


@dataclass(frozen=True)
class ResponseBounds(Table):
    """``[response_limits]``: the response levels that flag a run or abort the campaign
    (:class:`dfid.ResponseLimits`)."""

    TABLE, AMENDABLE = "response_limits", True
    warn_peak: float | tuple[float, ...] | None = key(
        "floats",
        "Largest |response| before a run is flagged (per channel or for all).",
        words="none",
        check=positive,
    )
    abort_peak: float | tuple[float, ...] | None = key(
        "floats",
        "Largest |response| before the campaign aborts (the run is rejected; raise it "
        "and `dfid resume` to go on).",
        words="none",
        check=positive,
    )
    warn_rms: float | tuple[float, ...] | None = key(
        "floats", "Largest response RMS before a run is flagged.", words="none", check=positive
    )
    abort_rms: float | tuple[float, ...] | None = key(
        "floats",
        "Largest response RMS before the campaign aborts.",
        words="none",
        check=positive,
    )


@dataclass(frozen=True)
class Gate(Table):
    """``[gate]``: the checks every measurement passes (:class:`dfid.MeasurementGate`)."""

    TABLE, AMENDABLE = "gate", True
    check: bool = key(
        "bool",
        "Check every measurement before it is used (identification and every run): "
        "non-finite values, dead or dropped-out channels, a converter at full scale, a "
        "latency that jumped, a gain off from the model's prediction.",
        True,
    )
    retries: int = key(
        "int",
        "Acquisitions made again after one fails, before the campaign fails (DaqError).",
        DEFAULT_GATE.retries,
        check=at_least(0),
    )
    dropout: float = key(
        "float",
        "Shortest flat stretch that counts as a dropout (s).",
        DEFAULT_GATE.dropout,
        check=positive,
    )
    lag: float = key(
        "float",
        "Largest change of the latency from the first run's (s).",
        DEFAULT_GATE.lag,
        check=positive,
    )
    gain_db: float = key(
        "float",
        "Largest gain of a measurement off the model's prediction (dB).",
        DEFAULT_GATE.gain_db,
        check=positive,
    )
    full_scale: float | tuple[float, ...] | None = key(
        "floats",
        "The converter's full scale per output (or for all), in the response's unit.",
        words="the rig's `full_scale`",
        check=positive,
    )


@dataclass(frozen=True)
class Run(Table):
    """``[run]``: the budget of rig runs and how each run is judged."""

    TABLE, AMENDABLE = "run", True
    iterations: int = key(
        "int", "Rig runs in total, the first (the initial drive) included.", 20, check=at_least(1)
    )
    tol_db: float | None = key(
        "float",
        "Stop once every output's NEE is at or below this (dB).",
        words="none",
        check=negative,
    )
    drive: str | None = key(
        "str",
        "A drive file (any `dfid.io` format: one channel per rig input, at the rig's rate, "
        "as long as the target) that run 0 plays instead of zeros: a drive iterated "
        "before, or one cut by an edit. The session keeps a copy; it cannot be amended.",
        words="zeros",
    )
    slices: tuple[tuple[float, float], ...] | None = key(
        "intervals", "Adapt only within these time intervals (s).", words="the whole record"
    )
    relax: bool = key("bool", "Halve the step and redo a run that made the error grow.", True)
    ramp: float | tuple[float, ...] | None = key(
        "floats",
        "Level ramp: run 1 aims at this fraction of the target, run 2 at the next... "
        "(each in (0, 1], never decreasing), later runs at full level.",
        words="none",
        check=ramp_levels,
    )
    relax_tol: float = key(
        "float", "Growth of the error energy tolerated (a fraction).", 0.0, check=at_least(0)
    )
    align: bool | None = key(
        "bool",
        "Align each measurement to the model's prediction (for a DAQ with unknown latency).",
        words="true for the acoustic room",
    )


@dataclass(frozen=True)
class Stop(Table):
    """``[stop]``: the criterion (:class:`dfid.metrics.Criterion`) that ends a campaign
    early; empty: none."""

    TABLE, AMENDABLE = "stop", True
    #: The keys that say how a bound is measured: alone, they bound nothing.
    MEASURES: ClassVar[frozenset[str]] = frozenset({"exponent", "band"})
    nee_db: float | None = key(
        "float", "NEE at or below this on every channel (dB).", check=negative
    )
    spectral_nee_db: float | None = key(
        "float", "Spectral NEE at or below this (dB).", check=negative
    )
    rms_ratio_db: float | None = key(
        "float", "RMS level of every channel within ± this of its target's (dB).", check=positive
    )
    trac: float | None = key(
        "float",
        "TRAC (time response assurance criterion) at least this on every channel.",
        check=fraction,
    )
    global_rms_db: float | None = key(
        "float", "MIL-STD-810H global RMS error (1 s frames) within ± this (dB).", check=positive
    )
    global_asd_db: float | None = key(
        "float", "MIL-STD-810H global ASD error within ± this on every line (dB).", check=positive
    )
    global_srs_db: float | None = key(
        "float",
        "MIL-STD-810H global SRS error (maximax, Q = 10) within ± this (dB).",
        check=positive,
    )
    asd_db: float | None = key(
        "float", "Every ASD line within ± this of the target's (dB).", check=positive
    )
    pseudo_damage: float | None = key(
        "float", "Pseudo-damage ratio within 1 ± this.", check=positive
    )
    exponent: float = key("float", "Basquin exponent of the pseudo-damage.", 5.0, check=positive)
    band: tuple[float, float] | None = key(
        "interval", "Band of the spectral metrics (Hz).", words="the whole band", check=band
    )
