"""The simulated test benches as ready rigs, and :data:`BENCHES`, the registry the
configuration, the CLI and the demo use.

- :mod:`.springs`: the thesis's four SISO spring benches (chapter 3) and the quarter car
  (chapter 6);
- :mod:`.mimo`: a random stable MIMO plant (:func:`random_mimo`);
- :mod:`.targets`: their service and lap targets and identification drives;
- :func:`seven_post`, beyond the thesis: a full vehicle on a 7-post rig (7 drives × 12
  responses) for durability-size campaigns (:mod:`dfid.seven_post`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..rig import Rig, SimulatedRig
from ..seven_post import IDENTIFICATION_LEVEL, seven_post
from ..seven_post import identification_drive as seven_post_identification_drive
from .mimo import random_mimo
from .springs import FS, harsh_cubic, linear, mild_cubic, piecewise_linear, quarter_car
from .targets import (
    _quarter_car_drive,
    _white_drive,
    lap_target,
    service_target,
    spring_identification_drive,
)

__all__ = [
    "BENCHES",
    "FS",
    "SPRING",
    "Bench",
    "harsh_cubic",
    "lap_target",
    "linear",
    "mild_cubic",
    "piecewise_linear",
    "quarter_car",
    "random_mimo",
    "service_target",
    "seven_post",
    "spring_identification_drive",
]


@dataclass(frozen=True)
class Bench:
    """A bench of the registry: how to make it and how to identify it.

    Attributes
    ----------
    make : callable
        ``make(**options)`` returns the rig.
    identification : str
        What the identification drive is, in words.
    drive : callable
        ``drive(rig, seconds, seed)``: the identification drive, ``(samples, n_inputs)``.
    seconds : float
        The identification drive's default length (s).
    ridge : float
        A fixed least-squares ridge (relative) that suits this bench's drive without noise,
        for scripts; a campaign chooses its own from the record (``[model] ridge``,
        ``"auto"``).
    service : bool
        Whether :func:`service_target` has a target for it.
    taps : int
        FIR length its model needs: the impulse response's length to its noise.
    """

    make: Callable[..., SimulatedRig]
    identification: str
    drive: Callable[[Rig, float, int], np.ndarray]
    seconds: float
    ridge: float = 1e-9
    service: bool = True
    taps: int = 1000


def _spring_drive(rig: Rig, seconds: float, seed: int) -> np.ndarray:
    return spring_identification_drive(seconds, seed, fs=rig.fs)


_SPRING = "white-pink force, 3 kN RMS about -5 kN, flat to 5 Hz, -20 dB/decade to 150 Hz"

#: The thesis's four SISO spring benches (chapter 3), mildest first.
SPRING = ("linear", "piecewise_linear", "mild_cubic", "harsh_cubic")

#: Every bench by name: the registry the configuration, the CLI and the demo use.
BENCHES: dict[str, Bench] = {
    "linear": Bench(linear, _SPRING, _spring_drive, 25.0),
    "piecewise_linear": Bench(piecewise_linear, _SPRING, _spring_drive, 25.0),
    "mild_cubic": Bench(mild_cubic, _SPRING, _spring_drive, 25.0),
    "harsh_cubic": Bench(harsh_cubic, _SPRING, _spring_drive, 25.0),
    "quarter_car": Bench(
        quarter_car,
        "actuator force 1.5 kN RMS and road 10 mm RMS, white-pink 2-50 Hz",
        lambda rig, seconds, seed: _quarter_car_drive(seconds, seed),
        60.0,
        # The 0.86 Hz body mode rings for seconds: 1000 taps leave a lap target at -3 dB
        # after 7 Newton runs, 4000 reach -55.
        taps=4000,
        service=False,  # service_target is the SISO benches' and the 7-post's; lap_target is its
    ),
    "seven_post": Bench(
        seven_post,
        "independent 0.02-40 Hz noise on the seven actuators at "
        f"{IDENTIFICATION_LEVEL * 100:.0f} % of their limits",
        lambda rig, seconds, seed: seven_post_identification_drive(seconds, seed),
        120.0,
        # Band-limited to 40 Hz: the taps above it need a real ridge.
        ridge=1e-4,
    ),
    "random_mimo": Bench(
        random_mimo,
        "unit-RMS white noise on every input",
        _white_drive,
        20.0,
        service=False,
    ),
}
