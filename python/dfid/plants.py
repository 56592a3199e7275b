"""Simulated plants stepped in Rust: linear state space, Lur'e (linear + static nonlinear
feedback, thesis 3.5), and discrete-time state space.

Timing convention: sample k's output is taken at the start of the sample, before the drive
held over that sample acts, so ``y[k] = C x[k] + D u[k]``. With ``D = 0`` the plant is strictly
proper: ``u[k]`` first shows in ``y[k + 1]``. Every simulation starts from the current state
(zero after construction or :meth:`Plant.reset`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from . import _core
from ._arrays import as_float_array, as_signal, positive_float, positive_int
from .exceptions import ShapeError

__all__ = [
    "DeadZone",
    "FeedbackChannel",
    "PiecewiseLinear",
    "Plant",
    "Polynomial",
    "Saturation",
]


@dataclass(frozen=True)
class Polynomial:
    """``φ(v) = Σ_i coefficients[i] v**i``.

    Parameters
    ----------
    coefficients : sequence of float
        In ascending powers, starting with the constant.
    """

    coefficients: tuple[float, ...]

    def _spec(self) -> tuple[str, list[float]]:
        return "polynomial", [float(c) for c in self.coefficients]


@dataclass(frozen=True)
class PiecewiseLinear:
    """Continuous piecewise-linear ``φ``: ``slopes[0]`` left of ``breakpoints[0]``,
    ``slopes[i]`` between ``breakpoints[i-1]`` and ``breakpoints[i]``, last slope beyond, and
    ``φ(breakpoints[0]) = value_at_first``.

    Parameters
    ----------
    breakpoints : sequence of float
        Strictly increasing.
    slopes : sequence of float
        ``len(breakpoints) + 1`` of them.
    value_at_first : float
    """

    breakpoints: tuple[float, ...]
    slopes: tuple[float, ...]
    value_at_first: float = 0.0

    def _spec(self) -> tuple[str, list[float]]:
        if len(self.slopes) != len(self.breakpoints) + 1:
            raise ShapeError(
                f"{len(self.breakpoints)} breakpoints need {len(self.breakpoints) + 1} slopes, "
                f"got {len(self.slopes)}"
            )
        return "piecewise_linear", [
            float(self.value_at_first),
            *map(float, self.breakpoints),
            *map(float, self.slopes),
        ]


@dataclass(frozen=True)
class _Interval:
    lower: float
    upper: float
    _kind = ""

    def _spec(self) -> tuple[str, list[float]]:
        return self._kind, [float(self.lower), float(self.upper)]


@dataclass(frozen=True)
class Saturation(_Interval):
    """``φ(v) = clip(v, lower, upper)``.

    Parameters
    ----------
    lower, upper : float
        ``lower ≤ upper``.
    """

    _kind = "saturation"


@dataclass(frozen=True)
class DeadZone(_Interval):
    """``φ(v) = 0`` on ``[lower, upper]``, ``v - upper`` above and ``v - lower`` below.

    Parameters
    ----------
    lower, upper : float
        ``lower ≤ upper``.
    """

    _kind = "dead_zone"


Nonlinearity = Polynomial | PiecewiseLinear | Saturation | DeadZone


@dataclass(frozen=True)
class FeedbackChannel:
    """One static feedback path of a Lur'e plant (eqs 3.12-3.14).

    The channel signal is ``v = state_weights · x + input_weights · u``; ``φ(v)`` enters the
    state derivative through ``state_injection`` and the output through ``output_injection``.

    Parameters
    ----------
    nonlinearity : Polynomial, PiecewiseLinear, Saturation or DeadZone
    state_weights : array_like, shape (n_states,)
    state_injection : array_like, shape (n_states,)
    input_weights : array_like, shape (n_inputs,), optional
        Zeros when omitted.
    output_injection : array_like, shape (n_outputs,), optional
        Zeros when omitted.
    """

    nonlinearity: Nonlinearity
    state_weights: tuple[float, ...]
    state_injection: tuple[float, ...]
    input_weights: tuple[float, ...] | None = None
    output_injection: tuple[float, ...] | None = None

    def _spec(self, n_states: int, n_inputs: int, n_outputs: int) -> tuple:
        kind, params = self.nonlinearity._spec()

        def vec(v: object, n: int, name: str) -> list[float]:
            arr = np.zeros(n) if v is None else as_float_array(v, name, 1)
            if arr.shape != (n,):
                raise ShapeError(f"{name} must have {n} entries, got {arr.shape[0]}")
            return arr.tolist()

        return (
            kind,
            params,
            vec(self.state_weights, n_states, "state_weights"),
            vec(self.input_weights, n_inputs, "input_weights"),
            vec(self.state_injection, n_states, "state_injection"),
            vec(self.output_injection, n_outputs, "output_injection"),
        )


def _abcd(A: object, B: object, C: object, D: object | None) -> tuple[np.ndarray, ...]:
    A = as_float_array(A, "A", 2)
    B = as_float_array(B, "B", 2)
    C = as_float_array(C, "C", 2)
    n = A.shape[0]
    if A.shape != (n, n):
        raise ShapeError(f"A must be square, got shape {A.shape}")
    if B.shape[0] != n:
        raise ShapeError(f"B must have {n} rows (one per state), got shape {B.shape}")
    if C.shape[1] != n:
        raise ShapeError(f"C must have {n} columns (one per state), got shape {C.shape}")
    D = np.zeros((C.shape[0], B.shape[1])) if D is None else as_float_array(D, "D", 2)
    if D.shape != (C.shape[0], B.shape[1]):
        raise ShapeError(f"D must have shape {(C.shape[0], B.shape[1])}, got {D.shape}")
    return A, B, C, D


@dataclass
class Plant:
    """A plant stepped in Rust. Build one with :meth:`continuous`, :meth:`lure` or
    :meth:`discrete`.

    Attributes
    ----------
    A, B, C, D : ndarray
        The linear part, continuous or discrete as ``kind`` says.
    kind : {"continuous", "lure", "discrete"}
    fs : float
        Sample rate in Hz.
    channels : tuple of FeedbackChannel
        The nonlinear feedback of a Lur'e plant (empty otherwise).
    substeps : int
        RK4 steps per sample (continuous plants).
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    kind: str
    fs: float
    channels: tuple[FeedbackChannel, ...] = ()
    substeps: int = 1
    _handle: _core.Plant = field(repr=False, default=None)  # type: ignore[assignment]

    @classmethod
    def continuous(cls, A, B, C, D=None, *, fs: float, substeps: int = 8) -> Plant:
        """Continuous-time linear plant ``ẋ = A x + B u``, ``y = C x + D u``, with a
        zero-order-hold input at ``fs`` Hz integrated by ``substeps`` RK4 steps per sample.

        Parameters
        ----------
        A : array_like, shape (n_states, n_states)
        B : array_like, shape (n_states, n_inputs)
        C : array_like, shape (n_outputs, n_states)
        D : array_like, shape (n_outputs, n_inputs), optional
            Zeros when omitted.
        fs : float
            Sample rate in Hz.
        substeps : int
            RK4 steps per sample.
        """
        return cls.lure(A, B, C, D, channels=(), fs=fs, substeps=substeps)

    @classmethod
    def lure(cls, A, B, C, D=None, *, channels, fs: float, substeps: int = 8) -> Plant:
        """Lur'e plant: the continuous linear part plus static nonlinear feedback channels
        (a sequence of :class:`FeedbackChannel`). With no channels, exactly the linear plant.

        Every φ is evaluated inside every RK4 stage; a substep over which some channel's
        signal crosses a kink (a breakpoint, a saturation or dead-zone edge) is redone in 32
        finer steps, so piecewise laws keep the integration's accuracy.

        Parameters
        ----------
        A : array_like, shape (n_states, n_states)
        B : array_like, shape (n_states, n_inputs)
        C : array_like, shape (n_outputs, n_states)
        D : array_like, shape (n_outputs, n_inputs), optional
            Zeros when omitted.
        channels : sequence of FeedbackChannel
        fs : float
            Sample rate in Hz.
        substeps : int
            RK4 steps per sample.
        """
        A, B, C, D = _abcd(A, B, C, D)
        fs = positive_float(fs, "fs")
        substeps = positive_int(substeps, "substeps")
        channels = tuple(channels)
        specs = [ch._spec(A.shape[0], B.shape[1], C.shape[0]) for ch in channels]
        if specs:
            core = _core.Plant.lure(A, B, C, D, 1.0 / fs, substeps, specs)
            kind = "lure"
        else:
            core = _core.Plant.continuous(A, B, C, D, 1.0 / fs, substeps)
            kind = "continuous"
        return cls(A, B, C, D, kind, fs, channels, substeps, core)

    @classmethod
    def discrete(cls, A, B, C, D=None, *, fs: float) -> Plant:
        """Discrete-time plant ``x[k+1] = A x[k] + B u[k]``, ``y[k] = C x[k] + D u[k]``.

        Parameters
        ----------
        A : array_like, shape (n_states, n_states)
        B : array_like, shape (n_states, n_inputs)
        C : array_like, shape (n_outputs, n_states)
        D : array_like, shape (n_outputs, n_inputs), optional
            Zeros when omitted.
        fs : float
            Sample rate in Hz.
        """
        A, B, C, D = _abcd(A, B, C, D)
        fs = positive_float(fs, "fs")
        return cls(A, B, C, D, "discrete", fs, (), 1, _core.Plant.discrete(A, B, C, D))

    @property
    def n_inputs(self) -> int:
        return self.B.shape[1]

    @property
    def n_outputs(self) -> int:
        return self.C.shape[0]

    @property
    def n_states(self) -> int:
        return self.A.shape[0]

    @property
    def state(self) -> np.ndarray:
        """The state vector, shape ``(n_states,)``."""
        return self._handle.state

    @state.setter
    def state(self, x: object) -> None:
        x = as_float_array(x, "state", 1)
        if x.shape != (self.n_states,):
            raise ShapeError(f"state must have {self.n_states} entries, got {x.shape[0]}")
        self._handle.state = x

    def reset(self) -> None:
        """Return to rest (zero state)."""
        self._handle.reset()

    def step(self, u: object) -> np.ndarray:
        """Output for input ``u`` at this sample, then advance one sample.

        Parameters
        ----------
        u : array_like, shape (n_inputs,)

        Returns
        -------
        ndarray, shape (n_outputs,)
        """
        u = as_float_array(np.atleast_1d(np.asarray(u)), "u", 1)
        if u.shape != (self.n_inputs,):
            raise ShapeError(f"u must have {self.n_inputs} entries, got {u.shape[0]}")
        return self._handle.step(u)

    def simulate(self, drive: object) -> np.ndarray:
        """Run ``drive`` from the current state.

        Parameters
        ----------
        drive : array_like, shape (samples, n_inputs)

        Returns
        -------
        ndarray, shape (samples, n_outputs)
            The outputs; the state is left where the record ends. Ctrl-C interrupts.
        """
        u = as_signal(drive, "drive", self.n_inputs)
        return self._handle.simulate(u)
