"""Faults injected into a rig's measurements, to check that the measurement gate
(:class:`dfid.MeasurementGate`) catches what a real rig's sensors and DAQ do.

    >>> rig = FaultyRig(benches.linear().with_noise(40, seed=1), "dropout", seed=2)
"""

from __future__ import annotations

import numpy as np

from ._arrays import rng_from
from .exceptions import ParameterError
from .rig import Rig, StandIn, checked_rig

__all__ = ["FAULTS", "FaultyRig"]

#: What :class:`FaultyRig` can do to a measurement.
FAULTS = ("dropout", "stuck", "latency", "gain", "nan")


class FaultyRig(StandIn):
    """A rig whose measurements carry one fault, on a random output channel from a random
    moment of each run (in its middle half).

    - ``dropout``: the channel reads exact zeros from then on (a cable that dropped out, a
      sound card returning silence).
    - ``stuck``: it holds the value it had then (a DAQ channel that froze).
    - ``latency``: the whole record arrives ``shift`` seconds later (a latency jump).
    - ``gain``: the channel reads ``gain_db`` off (a sensitivity or range set wrong).
    - ``nan``: a few samples are NaN.

    Parameters
    ----------
    rig : Rig
    fault : str
        One of :data:`FAULTS`.
    faulty : float
        The fraction of runs that carry the fault (the others are measured as they are).
    shift : float
        Seconds, for ``latency``.
    gain_db : float
        dB (the sign drawn at random), for ``gain``.
    seed : int, optional

    Attributes
    ----------
    faulted : list of bool
        Whether each run so far carried the fault.
    """

    def __init__(
        self,
        rig: Rig,
        fault: str,
        *,
        faulty: float = 1.0,
        shift: float = 0.01,
        gain_db: float = 6.0,
        seed: int | None = None,
    ) -> None:
        if fault not in FAULTS:
            raise ParameterError(f"fault must be one of {', '.join(FAULTS)}, got {fault!r}")
        if not 0 <= float(faulty) <= 1:
            raise ParameterError(f"faulty must be a fraction in [0, 1], got {faulty}")
        self.rig = checked_rig(rig)
        super().__init__(rig)
        self.fault, self.faulty = fault, float(faulty)
        self.shift, self.gain_db = float(shift), float(gain_db)
        self.rng = rng_from(seed)
        self.faulted: list[bool] = []

    def __repr__(self) -> str:
        return f"FaultyRig({self.rig!r}, {self.fault!r}, faulty={self.faulty:g})"

    def run(self, drive: object) -> np.ndarray:
        """The rig's measurement of ``drive``, with the fault when this run draws it.

        Parameters
        ----------
        drive : array_like, shape (samples, n_inputs)

        Returns
        -------
        ndarray, shape (samples, n_outputs)
        """
        y = np.array(self.rig.run(np.asarray(drive, dtype=float)), dtype=np.float64)
        hit = bool(self.rng.uniform() < self.faulty)
        self.faulted.append(hit)
        if not hit:
            return y
        k, c = y.shape
        ch = int(self.rng.integers(c))
        at = int(self.rng.integers(k // 4, 3 * k // 4))
        if self.fault == "dropout":
            y[at:, ch] = 0.0
        elif self.fault == "stuck":
            y[at:, ch] = y[at, ch]
        elif self.fault == "latency":
            n = max(1, int(round(self.shift * self.fs)))
            y = np.r_[np.zeros((n, c)), y[:-n]]
        elif self.fault == "gain":
            y[:, ch] = y[:, ch] * 10 ** (float(self.rng.choice([-1, 1])) * self.gain_db / 20)
        else:
            y[self.rng.integers(at, k, size=3), ch] = np.nan
        return y
