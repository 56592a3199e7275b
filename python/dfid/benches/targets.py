"""The benches' targets (a service load, random laps nobody tuned for) and their
identification drives."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .._arrays import positive_float, rng_from
from .._lazy import lazy
from ..exceptions import ParameterError
from ..rig import Rig, SimulatedRig, checked_rig
from ..seven_post import road_load
from ..signals import iso8608_road, taper, white_pink_noise
from .springs import FS, STIFFNESS

if TYPE_CHECKING:
    import scipy.signal
else:
    scipy = lazy("scipy")


def service_target(
    rig: SimulatedRig,
    seconds: float = 25.0,
    seed: int | np.random.Generator | None = 0,
    *,
    peak: float = -0.10,
    return_drive: bool = False,
) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
    """A realistic target: for a SISO bench, chassis displacement over a race lap like
    thesis Fig 3.4; for :func:`seven_post`, the twelve responses to a road load
    (:func:`dfid.seven_post.road_load`: varying speed over ISO 8608 sections, aero and
    load transfer), whose drive is within the rig's limits.

    The SISO construction follows.

    Construction, so that an exact drive exists: a lap speed profile v(t) between about 30
    and 70 m/s (a few straights and corners, content below 0.3 Hz) gives a normalised
    downforce ``a(t) = (v / 70)²``; an ISO 8608 class C road at the mean speed, high-passed at
    0.5 Hz and low-passed at 50 Hz and normalised to unit RMS, gives ``r(t)``. The force is
    ``F(t) = -g · a(t) (1 + 0.25 r(t))``: the road load rides on the aero load, so the spring
    stays in compression. ``a`` fades in and out over 5 s and ``r`` over 6 s (cosine ramps),
    and the load ends 1 s before the record so the response comes to rest. The gain g is found
    by iterating simulations of ``rig`` until the response's minimum is ``peak`` (-10 cm, past
    the -5 cm binding point). The target is that response: over 99 % of its energy below
    10 Hz, content to ~50 Hz, zero at both ends; the only positive values are the release
    overshoot when the load ends (about 0.1 mm on the harsh cubic bench, less on the others).

    Parameters
    ----------
    rig : SimulatedRig
        A SISO bench (force in, displacement out), or :func:`seven_post`.
    seconds : float
    seed : int or Generator
    peak : float
        The most negative displacement of a SISO target, in m.
    return_drive : bool
        Also return the force that produces the target exactly.

    Returns
    -------
    target : ndarray, shape (samples, 1)
    drive : ndarray, shape (samples, 1)
        Only with ``return_drive``.
    """
    checked_rig(rig)
    if getattr(rig, "name", "") == "seven post":
        drive = road_load(seconds, seed, fs=rig.fs)
        target = rig.run(drive)
        return (target, drive) if return_drive else target
    if rig.n_inputs != 1 or rig.n_outputs != 1:
        raise ParameterError(
            f"service_target needs a SISO bench or seven_post(), got {rig.n_outputs}x{rig.n_inputs}"
        )
    if peak >= 0:
        raise ParameterError(f"peak must be negative (compression), got {peak}")
    drive = _lap_force(rig, rng_from(seed), positive_float(seconds, "seconds"), peak)
    target = rig.run(drive)
    return (target, drive) if return_drive else target


def _lap_force(
    rig: SimulatedRig,
    rng: np.random.Generator,
    seconds: float,
    peak: float,
    *,
    speeds: int = 5,
    road_class: str = "C",
    road_share: float = 0.25,
    road_band: float = 50.0,
) -> np.ndarray:
    """:func:`service_target`'s force, with its choices as arguments: ``speeds`` sinusoids
    in the lap speed, the road's ISO 8608 class, its share of the load and its upper band
    edge (Hz)."""
    fs = rig.fs
    n = int(round(seconds * fs))
    t = np.arange(n) / fs
    v = np.zeros(n)
    for f in rng.uniform(0.04, 0.3, speeds):
        v += rng.uniform(0.5, 1.0) * np.sin(2 * np.pi * f * t + rng.uniform(0, 2 * np.pi))
    v = 30 + 40 * (v - v.min()) / (v.max() - v.min())
    aero = (v / 70.0) ** 2
    road = iso8608_road(seconds, fs, speed=float(v.mean()), road_class=road_class, seed=rng)[:, 0]
    edge = min(road_band, 0.45 * fs)
    band = scipy.signal.butter(4, [0.5, edge], "bandpass", fs=fs, output="sos")
    road = scipy.signal.sosfiltfilt(band, road)
    road /= np.sqrt(np.mean(road**2))
    # The load ends 1 s before the record so the response has come to rest at the end;
    # the road load fades in and out more slowly than the aero load it rides on.
    live = n - int(round(min(1.0, seconds / 10) * fs))
    ramp_aero, ramp_road = min(5.0, seconds / 5), min(6.0, seconds / 4)
    a = np.zeros(n)
    a[:live] = taper(aero[:live], fs, ramp_aero)[:, 0]
    r = np.zeros(n)
    r[:live] = taper(road[:live], fs, ramp_road)[:, 0]
    shape = (-a * (1 + road_share * r))[:, None]
    gain = abs(peak) * STIFFNESS
    for _ in range(30):
        y = rig.run(gain * shape)
        ratio = peak / y.min()
        if abs(ratio - 1) < 1e-6:
            break
        gain *= ratio
    return gain * shape


def lap_target(
    rig: SimulatedRig, seed: int | np.random.Generator | None = 0, *, return_drive: bool = False
) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
    """A random lap target nobody tuned for, for the robustness suite: like
    :func:`service_target`, with every choice drawn from ``seed``.

    SISO benches: 15-40 s, a peak compression of 5-12 cm, 3-8 speed components, an ISO 8608
    class B, C or D road carrying 10-40 % of the load, band-limited at 20-60 Hz. The quarter
    car: its actuator force and road, white-pink over a random band within 1-60 Hz at random
    levels. The seven-post: :func:`dfid.seven_post.road_load` over 20-60 s at 10-25 m/s mean
    speed. Any other rig (e.g. :func:`random_mimo`): band-limited noise on every input over a
    random band, tapered. Every target has a drive that makes it exactly.

    Parameters
    ----------
    rig : SimulatedRig
    seed : int or Generator
    return_drive : bool
        Also return that drive.

    Returns
    -------
    target : ndarray, shape (samples, n_outputs)
    drive : ndarray, shape (samples, n_inputs)
        Only with ``return_drive``.
    """
    checked_rig(rig)
    rng = rng_from(seed)
    fs = rig.fs
    if getattr(rig, "name", "") == "seven post":
        speed = (float(rng.uniform(8, 15)), float(rng.uniform(20, 35)))
        drive = road_load(float(rng.uniform(20, 60)), rng, fs=fs, speed=speed)
    elif rig.n_inputs == 1 and rig.n_outputs == 1:
        drive = _lap_force(
            rig,
            rng,
            float(rng.uniform(15, 40)),
            -float(rng.uniform(0.05, 0.12)),
            speeds=int(rng.integers(3, 9)),
            road_class=str(rng.choice(["B", "C", "D"])),
            road_share=float(rng.uniform(0.1, 0.4)),
            road_band=float(rng.uniform(20, 60)),
        )
    else:
        seconds = float(rng.uniform(15, 40))
        low = float(rng.uniform(1, 5))
        high = float(rng.uniform(20, min(60, 0.4 * fs)))
        sos = scipy.signal.butter(4, [low, high], "bandpass", fs=fs, output="sos")
        n = int(round(seconds * fs))
        x = scipy.signal.sosfiltfilt(sos, rng.standard_normal((n, rig.n_inputs)), axis=0)
        x /= np.sqrt(np.mean(x**2, axis=0))
        if getattr(rig, "name", "") == "quarter car":
            x *= np.array([1500.0, 0.01]) * rng.uniform(0.3, 1.0, 2)
        drive = taper(x, fs, min(1.0, seconds / 10))
    target = rig.run(drive)
    return (target, drive) if return_drive else target


def spring_identification_drive(
    seconds: float = 25.0, seed: int | np.random.Generator | None = 7, *, fs: float = FS
) -> np.ndarray:
    """The SISO benches' identification drive (thesis Fig 3.5): white-pink force, flat to
    5 Hz and -20 dB/decade to 150 Hz, 3 kN RMS about a -5 kN preload so the spring works in
    compression as in service, tapered over 0.5 s.

    Parameters
    ----------
    seconds : float
    seed : int or Generator
    fs : float
        Hz.

    Returns
    -------
    ndarray, shape (samples, 1), N
    """
    x = white_pink_noise(seconds, fs, rms=3000.0, seed=seed) - 5000.0
    return taper(x, fs, 0.5)


def _quarter_car_drive(seconds: float, seed: int) -> np.ndarray:
    """Actuator force (1.5 kN RMS) and road displacement (10 mm RMS), white-pink 2-50 Hz."""
    force = 1500.0 * white_pink_noise(seconds, FS, f1=2.0, f2=50.0, seed=seed)
    road = 0.01 * white_pink_noise(seconds, FS, f1=2.0, f2=50.0, seed=seed + 1)
    return np.column_stack([force[:, 0], road[:, 0]])


def _white_drive(rig: Rig, seconds: float, seed: int) -> np.ndarray:
    """Unit-RMS white noise on every input, tapered over 0.5 s."""
    n = int(round(positive_float(seconds, "seconds") * rig.fs))
    return taper(rng_from(seed).standard_normal((n, rig.n_inputs)), rig.fs, 0.5)
