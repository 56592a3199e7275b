"""The thesis's simulated test benches as ready rigs.

SISO benches (chapter 3, Tables 3.1-3.3): a 200 kg mass on a spring and a 3 kNs/m damper,
driven by a force F (N), measured by its displacement y (m), sampled at 1 kHz. They share
the linear dynamics ``m ÿ + b ẏ + k_s y = F`` (k_s = 65 kN/m); the nonlinear ones add the
rest of their spring law as a static feedback channel of a Lur'e plant (thesis 3.5), and all
are integrated exactly (RK4 inside every sample, the nonlinearity in every stage).

Beyond the thesis: :func:`seven_post`, a full vehicle on a 7-post rig (7 drives × 12
responses) for durability-size campaigns.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ._arrays import positive_float, positive_int, rng_from
from ._lazy import lazy
from .exceptions import ParameterError
from .plants import FeedbackChannel, PiecewiseLinear, Plant, Polynomial
from .rig import Rig, SimulatedRig, checked_rig
from .seven_post import IDENTIFICATION_LEVEL, road_load, seven_post
from .seven_post import identification_drive as seven_post_identification_drive
from .signals import iso8608_road, taper, white_pink_noise

if TYPE_CHECKING:
    import scipy.linalg
    import scipy.signal
else:
    scipy = lazy("scipy")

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


def random_mimo(
    n_outputs: int,
    n_inputs: int,
    order: int,
    seed: int | np.random.Generator | None = 0,
    *,
    minimum_phase: bool = True,
    pole_radius: tuple[float, float] = (0.3, 0.8),
    zero_radius: tuple[float, float] = (0.1, 0.7),
    fs: float = FS,
) -> SimulatedRig:
    """A random stable discrete MIMO plant, what MATLAB's ``drss`` gave the thesis (6.3),
    with guarantees instead of a search.

    Construction: A is block diagonal in real modal form with poles drawn in the annulus
    ``pole_radius`` (complex pairs, plus one real pole when ``order`` is odd), so it is stable
    with ``max |pole| ≤ pole_radius[1]``; B is Gaussian and redrawn until (A, B) passes the
    PBH controllability test. With ``minimum_phase`` the leading square ``s x s`` block
    (``s = min(n_outputs, n_inputs)``) gets an invertible D_s and ``C_s = D_s K`` where K places
    the eigenvalues of ``A - B_s K`` (the transmission zeros) at random points with radius in
    ``zero_radius``; a tall or wide plant's transmission zeros are a subset of that block's, so
    the whole plant is minimum phase. Without it, C and D are Gaussian.

    Parameters
    ----------
    n_outputs, n_inputs, order : int
        Sensors N, actuators M and states.
    seed : int or numpy.random.Generator, optional
    minimum_phase : bool
        Place the transmission zeros inside the unit circle (a stable inverse exists).
    pole_radius : (float, float)
        Range of pole radii, ``0 ≤ low ≤ high < 1``; the high end bounds the FIR length.
    zero_radius : (float, float)
        Range of the transmission zeros' radii when ``minimum_phase``.
    fs : float
        Sample rate in Hz.

    Returns
    -------
    SimulatedRig
        Its plant's ``A, B, C, D`` are the matrices.
    """
    n_outputs = positive_int(n_outputs, "n_outputs")
    n_inputs = positive_int(n_inputs, "n_inputs")
    order = positive_int(order, "order")
    lo, hi = (float(r) for r in pole_radius)
    if not 0 <= lo <= hi < 1:
        raise ParameterError(f"pole_radius must satisfy 0 ≤ low ≤ high < 1, got {pole_radius}")
    zlo, zhi = (float(r) for r in zero_radius)
    if not 0 <= zlo <= zhi < 1:
        raise ParameterError(f"zero_radius must satisfy 0 ≤ low ≤ high < 1, got {zero_radius}")
    rng = rng_from(seed)

    def conjugate_set(k: int, r_lo: float, r_hi: float) -> np.ndarray:
        """k points, in conjugate pairs (plus a real one if k is odd), distinct."""
        pairs = k // 2
        r = rng.uniform(r_lo, r_hi, pairs)
        th = rng.uniform(0.15, np.pi - 0.15, pairs)
        pts = [*(r * np.exp(1j * th)), *(r * np.exp(-1j * th))]
        if k % 2:
            pts.append(rng.uniform(r_lo, r_hi) * rng.choice([-1.0, 1.0]))
        return np.array(pts)

    poles = conjugate_set(order, lo, hi)
    A = np.zeros((order, order))
    i = 0
    for p in poles[: order // 2]:
        A[i : i + 2, i : i + 2] = [[p.real, p.imag], [-p.imag, p.real]]
        i += 2
    if order % 2:
        A[-1, -1] = poles[-1].real
    for _ in range(100):
        B = rng.standard_normal((order, n_inputs))
        if _controllable(A, B):
            break
    else:  # pragma: no cover - probability zero
        raise ParameterError("could not draw a controllable B; try another seed")
    C = rng.standard_normal((n_outputs, order))
    D = rng.standard_normal((n_outputs, n_inputs))
    if minimum_phase:
        # The square corner of s inputs and outputs carries the zeros (at most the order).
        s = min(n_outputs, n_inputs, order)
        Ds = rng.standard_normal((s, s)) + 2.0 * np.eye(s)
        zeros = conjugate_set(order, zlo, zhi)
        Bs = B[:, :s]
        if s < order:
            K = scipy.signal.place_poles(A, Bs, zeros, method="YT").gain_matrix
        else:  # square B_s: A - B_s K = Z for any Z with the chosen eigenvalues
            K = np.linalg.solve(Bs, A - _real_modal(zeros))
        C[:s] = Ds @ K
        D[:s, :s] = Ds
    plant = Plant.discrete(A, B, C, D, fs=fs)
    return SimulatedRig(plant, name=f"random MIMO {n_outputs}x{n_inputs} order {order}")


def _real_modal(points: np.ndarray) -> np.ndarray:
    n = len(points)
    Z = np.zeros((n, n))
    i = 0
    for p in points[: n // 2]:
        Z[i : i + 2, i : i + 2] = [[p.real, p.imag], [-p.imag, p.real]]
        i += 2
    if n % 2:
        Z[-1, -1] = points[-1].real
    return Z


def _controllable(A: np.ndarray, B: np.ndarray) -> bool:
    """PBH test: rank [A - λI, B] = n at every eigenvalue λ of A."""
    n = A.shape[0]
    for lam in np.linalg.eigvals(A):
        M = np.hstack([A - lam * np.eye(n), B])
        if np.linalg.matrix_rank(M, tol=1e-9 * max(1.0, np.abs(M).max())) < n:
            return False
    return True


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
