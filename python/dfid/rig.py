"""The rig protocol every rig implements, and a simulated rig around a Rust plant."""

from __future__ import annotations

import numbers
from collections.abc import Sequence
from typing import TYPE_CHECKING, Protocol, runtime_checkable

import numpy as np

from ._arrays import as_signal, rng_from
from .exceptions import ParameterError, ShapeError
from .plants import Plant

if TYPE_CHECKING:
    from .limits import DriveLimits
    from .models import FirModel

__all__ = [
    "CHANNEL_ATTRIBUTES",
    "ModelRig",
    "Rig",
    "SimulatedRig",
    "StandIn",
    "channels_of",
    "checked_drive",
]


@runtime_checkable
class Rig(Protocol):
    """What dfid needs of a test rig: play a drive, return the measured response.

    Attributes
    ----------
    fs : float
        Sample rate in Hz of drives and responses.
    n_inputs, n_outputs : int
        Actuator and sensor channel counts.
    input_names, input_units, output_names, output_units : sequence of str
    """

    # Read-only properties: a rig may hold them as plain (or tuple) attributes.
    @property
    def fs(self) -> float: ...
    @property
    def n_inputs(self) -> int: ...
    @property
    def n_outputs(self) -> int: ...
    @property
    def input_names(self) -> Sequence[str]: ...
    @property
    def input_units(self) -> Sequence[str]: ...
    @property
    def output_names(self) -> Sequence[str]: ...
    @property
    def output_units(self) -> Sequence[str]: ...

    def run(self, drive: np.ndarray) -> np.ndarray:
        """Play ``drive`` from rest and measure.

        Parameters
        ----------
        drive : ndarray, shape (samples, n_inputs)

        Returns
        -------
        ndarray, shape (samples, n_outputs)
        """
        ...


CHANNEL_ATTRIBUTES = (
    "fs",
    "n_inputs",
    "n_outputs",
    "input_names",
    "input_units",
    "output_names",
    "output_units",
)


def checked_rig(rig: object, name: str = "rig") -> Rig:
    """``rig`` if it has what the :class:`Rig` protocol asks (``fs``, the channel counts
    and ``run``).

    Parameters
    ----------
    rig : object
    name : str
        For the message.

    Raises
    ------
    ParameterError
        Something is missing.
    """
    missing = [a for a in ("fs", "n_inputs", "n_outputs") if not hasattr(rig, a)]
    if not callable(getattr(rig, "run", None)):
        missing.append("run()")
    if missing:
        raise ParameterError(
            f"{name} must be a dfid Rig (fs, n_inputs, n_outputs, run()); "
            f"{type(rig).__name__} lacks {', '.join(missing)}"
        )
    return rig  # type: ignore[return-value]


def channels_of(rig: Rig) -> dict:
    """The protocol's attributes of ``rig`` (sample rate, channel counts, names, units), its
    ``limits`` (None if it has none), its converter's ``full_scale`` and ``resolution``
    where it has them (what the measurement gate reads) and whether it says its
    measurements are ``aligned`` to the model, for a wrapper that stands in for it.

    Parameters
    ----------
    rig : Rig
    """
    out = {name: getattr(rig, name) for name in CHANNEL_ATTRIBUTES}
    out["limits"] = getattr(rig, "limits", None)
    for name in ("full_scale", "resolution"):  # its converter's, which the gate reads
        if getattr(rig, name, None) is not None:
            out[name] = getattr(rig, name)
    out["aligned"] = bool(getattr(rig, "aligned", False))
    return out


class StandIn:
    """A rig that stands in for another (replaying, aligning, simulating it): the other's
    sample rate, channel counts, names, units and limits.

    Parameters
    ----------
    rig : Rig
    """

    fs: float
    n_inputs: int
    n_outputs: int
    input_names: Sequence[str]
    input_units: Sequence[str]
    output_names: Sequence[str]
    output_units: Sequence[str]
    limits: DriveLimits | None
    aligned: bool

    def __init__(self, rig: Rig) -> None:
        vars(self).update(channels_of(rig))


def checked_drive(
    drive: object, n_inputs: int, limits: DriveLimits | None = None, fs: float | None = None
) -> np.ndarray:
    """``drive`` as float64 ``(samples, n_inputs)``, finite and within ``limits``.

    Raises :class:`~dfid.exceptions.ShapeError`, :class:`~dfid.exceptions.NonFiniteError` or
    :class:`~dfid.exceptions.DriveLimitError`; a rig calls this before anything reaches its
    hardware, so a drive over the limits is refused even when the caller bypassed
    :func:`dfid.replicate`.

    Parameters
    ----------
    drive : array_like, shape (samples, n_inputs)
    n_inputs : int
        The rig's actuator count.
    limits : DriveLimits, optional
    fs : float, optional
        Hz; needed with ``limits`` (for the rate limit).

    Returns
    -------
    ndarray, shape (samples, n_inputs)
    """
    u = as_signal(drive, "drive", n_inputs)
    if limits is not None:
        if fs is None:
            raise ValueError("fs is needed to check the rate limit")
        limits.check(u, fs)
    return u


def _names(given: Sequence[str] | None, prefix: str, n: int, what: str) -> tuple[str, ...]:
    if given is None:  # units (no prefix) default to none, not to "0", "1"...
        return tuple(f"{prefix}{i}" if prefix else "" for i in range(n))
    names = tuple(str(g) for g in given)
    if len(names) != n:
        raise ShapeError(f"{what} has {len(names)} entries but the plant has {n} channels")
    return names


class SimulatedRig:
    """A rig simulated by a :class:`~dfid.plants.Plant`, with optional measurement noise.

    Parameters
    ----------
    plant : Plant
    name : str
    input_names, input_units, output_names, output_units : sequence of str, optional
    snr_db : float, optional
        Measurement noise: white Gaussian noise on each output channel at this
        signal-to-noise ratio (dB, from the RMS of that channel's clean response).
    noise_rms : float or array_like, optional
        A noise floor instead: white Gaussian noise of this RMS on each output (its unit),
        whatever the drive (a sensor's and a DAQ's own noise); what
        :func:`dfid.ident.noise_floor` measures.
    seed : int or numpy.random.Generator, optional
        Seeds the noise. With an int (or None) the noise of each acquisition is drawn from
        ``default_rng([entropy, n])`` for the acquisition counter ``n``, so a rig made again
        with the same seed and ``acquisitions`` set to n measures acquisition n exactly
        again (what resuming a session relies on); a Generator is drawn from in turn.
    limits : DriveLimits, optional
        The rig's actuator limits: :meth:`run` refuses a drive beyond them, and
        :func:`dfid.replicate` checks every drive against them when given none.

    Attributes
    ----------
    acquisitions : int
        Runs played so far; it selects the noise of the next run.

    Every :meth:`run` starts the plant from rest.
    """

    def __init__(
        self,
        plant: Plant,
        *,
        name: str = "simulated rig",
        input_names: Sequence[str] | None = None,
        input_units: Sequence[str] | None = None,
        output_names: Sequence[str] | None = None,
        output_units: Sequence[str] | None = None,
        snr_db: float | None = None,
        noise_rms: object | None = None,
        seed: int | np.random.Generator | None = None,
        limits: DriveLimits | None = None,
    ) -> None:
        self.plant = plant
        self.limits = limits
        self.name = name
        self.fs = plant.fs
        self.n_inputs = plant.n_inputs
        self.n_outputs = plant.n_outputs
        self.input_names = _names(input_names, "u", self.n_inputs, "input_names")
        self.input_units = _names(input_units, "", self.n_inputs, "input_units")
        self.output_names = _names(output_names, "y", self.n_outputs, "output_names")
        self.output_units = _names(output_units, "", self.n_outputs, "output_units")
        if snr_db is not None and (
            isinstance(snr_db, bool) or not isinstance(snr_db, numbers.Real)
        ):
            raise ParameterError(f"snr_db must be a number (dB), got {snr_db!r}")
        self.snr_db = None if snr_db is None else float(snr_db)
        if self.snr_db is not None and not np.isfinite(self.snr_db):
            raise ParameterError(f"snr_db must be finite, got {snr_db}")
        if noise_rms is not None and snr_db is not None:
            raise ParameterError("give snr_db or noise_rms, not both")
        self.noise_rms: np.ndarray | None = None
        if noise_rms is not None:
            floor = np.broadcast_to(np.asarray(noise_rms, dtype=float), (self.n_outputs,))
            if not np.all(np.isfinite(floor) & (floor >= 0)):
                raise ParameterError(f"noise_rms must be finite and ≥ 0, got {noise_rms}")
            self.noise_rms = floor.copy()
        rng_from(seed)  # refuses a seed that is not one
        self._seed = seed
        self._generator = seed if isinstance(seed, np.random.Generator) else None
        self._entropy = (
            None if isinstance(seed, np.random.Generator) else np.random.SeedSequence(seed).entropy
        )
        self.acquisitions = 0

    def __repr__(self) -> str:
        return (
            f"SimulatedRig({self.name!r}, {self.n_inputs} in x {self.n_outputs} out, "
            f"fs={self.fs:g} Hz, snr_db={self.snr_db})"
        )

    def run(self, drive: object) -> np.ndarray:
        """Play ``drive`` from rest.

        Parameters
        ----------
        drive : array_like, shape (samples, n_inputs)

        Returns
        -------
        ndarray, shape (samples, n_outputs)
            The response, with measurement noise when ``snr_db`` or ``noise_rms`` is set.
        """
        u = checked_drive(drive, self.n_inputs, self.limits, self.fs)
        self.plant.reset()
        y = self.plant.simulate(u)
        if self.snr_db is not None or self.noise_rms is not None:
            rng = self._generator or np.random.default_rng(
                [self._entropy, self.acquisitions]  # type: ignore[arg-type]
            )
            if self.noise_rms is not None:
                level = self.noise_rms
            else:
                assert self.snr_db is not None
                level = np.sqrt(np.mean(y**2, axis=0)) / 10 ** (self.snr_db / 20)
            y = y + rng.standard_normal(y.shape) * level
        self.acquisitions += 1
        return y

    def with_noise(
        self, snr_db: float, seed: int | np.random.Generator | None = None
    ) -> SimulatedRig:
        """The same rig with measurement noise.

        Parameters
        ----------
        snr_db : float
            Signal-to-noise ratio in dB, per output channel.
        seed : int or numpy.random.Generator, optional

        Returns
        -------
        SimulatedRig
        """
        return SimulatedRig(
            self.plant,
            name=self.name,
            input_names=self.input_names,
            input_units=self.input_units,
            output_names=self.output_names,
            output_units=self.output_units,
            snr_db=snr_db,
            seed=seed,
            limits=self.limits,
        )


class ModelRig:
    """An identified FIR model standing in for a rig: model-in-the-loop iteration (7.2.3)
    and estimation-based simulation passes run against it.

    Parameters
    ----------
    model : FirModel
    limits : DriveLimits, optional
        The real rig's limits, so that drives found against the model respect them.
    """

    def __init__(self, model: FirModel, *, limits: DriveLimits | None = None) -> None:
        self.model = model
        self.fs = model.fs
        self.n_inputs = model.n_inputs
        self.n_outputs = model.n_outputs
        self.input_names = _names(None, "u", self.n_inputs, "input_names")
        self.input_units = ("",) * self.n_inputs
        self.output_names = _names(None, "y", self.n_outputs, "output_names")
        self.output_units = ("",) * self.n_outputs
        self.limits = limits

    def __repr__(self) -> str:
        return f"ModelRig({self.n_inputs} in x {self.n_outputs} out, {self.model.n_taps} taps)"

    def run(self, drive: object) -> np.ndarray:
        """The model's response to ``drive`` from rest.

        Parameters
        ----------
        drive : array_like, shape (samples, n_inputs)

        Returns
        -------
        ndarray, shape (samples, n_outputs)

        Raises
        ------
        DriveLimitError
            The drive exceeds ``limits``.
        """
        return self.model.simulate(checked_drive(drive, self.n_inputs, self.limits, self.fs))
