"""The thesis's SISO spring benches (chapter 3, Tables 3.1-3.3) and the quarter car of
chapter 6.

A 200 kg mass on a spring and a 3 kNs/m damper, driven by a force F (N), measured by its
displacement y (m), sampled at 1 kHz. They share the linear dynamics ``m ÿ + b ẏ + k_s y =
F`` (k_s = 65 kN/m); the nonlinear ones add the rest of their spring law as a static
feedback channel of a Lur'e plant (thesis 3.5), and all are integrated exactly (RK4 inside
every sample, the nonlinearity in every stage).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .._arrays import positive_float
from .._lazy import lazy
from ..plants import FeedbackChannel, PiecewiseLinear, Plant, Polynomial
from ..rig import SimulatedRig

if TYPE_CHECKING:
    import scipy.signal
else:
    scipy = lazy("scipy")

FS = 1000.0
MASS = 200.0
DAMPING = 3e3
STIFFNESS = 6.5e4
#: RK4 steps per 1 ms sample: keeps the benches within 1e-9 m of an exact integration.
SUBSTEPS = 4


def _spring_bench(name: str, channel: FeedbackChannel | None, substeps: int) -> SimulatedRig:
    A = [[0.0, 1.0], [-STIFFNESS / MASS, -DAMPING / MASS]]
    B = [[0.0], [1.0 / MASS]]
    C = [[1.0, 0.0]]
    channels = () if channel is None else (channel,)
    plant = Plant.lure(A, B, C, channels=channels, fs=FS, substeps=substeps)
    return SimulatedRig(
        plant,
        name=name,
        input_names=("F",),
        input_units=("N",),
        output_names=("y",),
        output_units=("m",),
    )


def _spring(nonlinearity) -> FeedbackChannel:
    """The spring force beyond k_s y, fed back as -φ(y)/m into the acceleration."""
    return FeedbackChannel(
        nonlinearity, state_weights=(1.0, 0.0), state_injection=(0.0, -1.0 / MASS)
    )


def linear(*, substeps: int = SUBSTEPS) -> SimulatedRig:
    """Linear spring k_s = 65 kN/m (Table 3.1, eq 3.1).

    Parameters
    ----------
    substeps : int
        RK4 steps per 1 ms sample; the default keeps the bench within 1e-9 m of an exact
        integration (tested against scipy's DOP853).
    """
    return _spring_bench("linear", None, substeps)


def piecewise_linear(*, substeps: int = SUBSTEPS) -> SimulatedRig:
    """The spring binds at y = -5 cm: k_B = 30 kN/m more below it (Table 3.2, eq 3.5).

    Parameters
    ----------
    substeps : int
        RK4 steps per 1 ms sample; the default keeps the bench within 1e-9 m of an exact
        integration (tested against scipy's DOP853).
    """
    binding = PiecewiseLinear(breakpoints=(-0.05,), slopes=(3e4, 0.0), value_at_first=0.0)
    return _spring_bench("piecewise linear", _spring(binding), substeps)


def mild_cubic(*, substeps: int = SUBSTEPS) -> SimulatedRig:
    """F_s(y) = 1.2e7 y³ + 1.2e6 y² + 9.5e4 y (Table 3.3).

    Parameters
    ----------
    substeps : int
        RK4 steps per 1 ms sample; the default keeps the bench within 1e-9 m of an exact
        integration (tested against scipy's DOP853).
    """
    extra = Polynomial((0.0, 9.5e4 - STIFFNESS, 1.2e6, 1.2e7))
    return _spring_bench("mild cubic", _spring(extra), substeps)


def harsh_cubic(*, substeps: int = SUBSTEPS) -> SimulatedRig:
    """F'_s(y) = 2.5e7 y³ + 3e5 y² + 6.5e4 y (Table 3.3).

    Parameters
    ----------
    substeps : int
        RK4 steps per 1 ms sample; the default keeps the bench within 1e-9 m of an exact
        integration (tested against scipy's DOP853).
    """
    extra = Polynomial((0.0, 0.0, 3e5, 2.5e7))
    return _spring_bench("harsh cubic", _spring(extra), substeps)


def quarter_car(*, fs: float = FS) -> SimulatedRig:
    """The linear quarter car of chapter 6 (Table 6.1, eqs 6.4-6.5), ZOH-discretized.

    Inputs ``[F_a (N), x_r (m)]``: aero-loader force on the sprung mass and road
    displacement under the tyre. Outputs ``[x_s (m), x_s - x_u (m), x_s'' (m/s²)]``. The modes
    are at 0.86 Hz and 10.9 Hz with damping ratios 0.234 and 0.296 (the thesis's "5.4 and
    68.4 Hz" are rad/s).

    Parameters
    ----------
    fs : float
        Sample rate in Hz of the zero-order-hold discretization.
    """
    fs = positive_float(fs, "fs")
    ms, mu, ks, ku, bs = 1000.0, 75.0, 31.65e3, 326.5e3, 3000.0
    A = np.array(
        [
            [0, 1, 0, 0],
            [-ks / ms, -bs / ms, ks / ms, bs / ms],
            [0, 0, 0, 1],
            [ks / mu, bs / mu, -(ks + ku) / mu, -bs / mu],
        ]
    )
    B = np.array([[0, 0], [1 / ms, 0], [0, 0], [0, ku / mu]])
    C = np.array([[1, 0, 0, 0], [1, 0, -1, 0], [-ks / ms, -bs / ms, ks / ms, bs / ms]])
    D = np.array([[0, 0], [0, 0], [1 / ms, 0]])
    Ad, Bd, Cd, Dd, _ = scipy.signal.cont2discrete((A, B, C, D), 1.0 / fs, method="zoh")
    plant = Plant.discrete(Ad, Bd, Cd, Dd, fs=fs)
    return SimulatedRig(
        plant,
        name="quarter car",
        input_names=("F_a", "x_r"),
        input_units=("N", "m"),
        output_names=("x_s", "x_s - x_u", "x_s''"),
        output_units=("m", "m", "m/s^2"),
    )
