"""A full vehicle on a 7-post rig: a 7-DOF passenger car as one Lur'e plant, and its road
load (a drive at varying speed over ISO 8608 sections, with aero and inertial load transfer
through the three aero loaders).

Coordinates (SI, from static equilibrium, up positive): body heave ``z`` at the centre of
gravity, pitch ``θ`` (front up) and roll ``φ`` (left up), and the four wheel (unsprung)
heaves ``z_u`` in the order FL, FR, RL, RR. A body corner at ``(x_i, y_i)`` (x forward from
the CG, y to the left) moves ``z + x_i θ + y_i φ``; suspension travel ``s_i = z_u,i - z_c,i``
is positive in compression (bump).

Each corner carries a linear spring (an anti-roll bar couples the two of an axle), an
asymmetric digressive damper (rebound stiffer than compression, both softening past a knee
velocity: piecewise linear in velocity), a progressive bump stop that engages after
``BUMP_GAP`` of compression (three stiffening segments), and a tyre that is a linear spring
while in contact and lifts off (carries no load) once the wheel rises by its static
deflection. Twelve feedback channels in all, each evaluated inside every Runge-Kutta stage.

Parameters are those of a mid-size passenger car (about 1.6 t kerb): masses, inertias and
geometry as the typical D-segment values of Gillespie, *Fundamentals of Vehicle Dynamics*
(SAE, 1992), ch. 5 and Table 5.1 ranges; spring, damper and tyre rates from Milliken &
Milliken, *Race Car Vehicle Dynamics* (SAE, 1995), ch. 16 (ride frequencies 1.2-1.6 Hz,
damping ratio 0.25-0.4, tyre vertical rate 200-300 kN/m), and Dixon, *The Shock Absorber
Handbook* (Wiley, 2007), ch. 5 (rebound/compression ratio 2-3, digressive valving with a
knee near 0.1 m/s). Rig limits are those of a typical hydraulic 7-post (wheel pans
±100 mm, 2 m/s; aero loaders ±8 kN).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ._arrays import positive_float, rng_from
from ._lazy import lazy
from .exceptions import ParameterError
from .limits import DriveLimits
from .plants import FeedbackChannel, PiecewiseLinear, Plant
from .rig import SimulatedRig
from .signals import ISO8608_CLASSES, taper

if TYPE_CHECKING:
    import scipy.signal
else:
    scipy = lazy("scipy")

__all__ = ["LIMITS", "identification_drive", "road_load", "seven_post"]

G = 9.81
MASS = 1400.0  # sprung mass, kg
PITCH_INERTIA = 2100.0  # kg m²
ROLL_INERTIA = 500.0  # kg m²
CG_TO_FRONT, CG_TO_REAR = 1.2, 1.5  # m (wheelbase 2.7 m)
HALF_TRACK = 0.775  # m (track 1.55 m)
CG_HEIGHT = 0.55  # m
UNSPRUNG = (45.0, 45.0, 40.0, 40.0)  # kg
SPRING = (30e3, 30e3, 28e3, 28e3)  # N/m at the wheel
TYRE = 250e3  # N/m
#: Anti-roll bars, N m/rad (front, rear): they resist the travel difference across an axle.
ANTI_ROLL = (40e3, 15e3)
#: Damper force law, N per m/s: (compression low, high), (rebound low, high), knee in m/s.
DAMPER_COMPRESSION = (1500.0, 700.0)
DAMPER_REBOUND = (4000.0, 1600.0)
DAMPER_KNEE = 0.1
#: Bump stop: engages after this much compression (m), then three stiffening segments.
BUMP_GAP = 0.05
BUMP_RATES = (20e3, 80e3, 300e3)  # N/m
BUMP_SEGMENT = 0.01  # m per segment before the last
#: Aero loaders: (x, y) where each pulls the body down.
LOADERS = ((1.0, 0.5), (1.0, -0.5), (-1.3, 0.0))
FS = 1000.0

CORNERS = (
    (CG_TO_FRONT, HALF_TRACK),
    (CG_TO_FRONT, -HALF_TRACK),
    (-CG_TO_REAR, HALF_TRACK),
    (-CG_TO_REAR, -HALF_TRACK),
)
CORNER_NAMES = ("FL", "FR", "RL", "RR")

#: The rig's actuator limits: wheel pans (m, m/s), aero loaders (N, N/s).
LIMITS = DriveLimits(
    min=[-0.1] * 4 + [-8e3] * 3,
    max=[0.1] * 4 + [8e3] * 3,
    max_rate=[2.0] * 4 + [200e3] * 3,
)
_LIMIT_MAX = np.asarray(LIMITS.max)
_LIMIT_RATE = np.asarray(LIMITS.max_rate)


def _static_tyre_deflection(i: int) -> float:
    """Static tyre deflection of corner i: the corner's share of the sprung weight plus its
    wheel, over the tyre rate."""
    front = CG_TO_REAR / (CG_TO_FRONT + CG_TO_REAR)
    share = front if i < 2 else 1 - front
    return (MASS * share / 2 + UNSPRUNG[i]) * G / TYRE


def _linear_part() -> tuple[
    np.ndarray, np.ndarray, np.ndarray, np.ndarray, tuple[np.ndarray, np.ndarray, np.ndarray]
]:
    """A, B, C, D of the springs and tyres (no dampers), and the channels' geometry."""
    n_q = 7  # z, θ, φ, z_u × 4
    n_x = 2 * n_q
    # corner displacement z_c = P @ q[:3]
    P = np.array([[1.0, x, y] for x, y in CORNERS])  # (4, 3)
    # travel s_i = z_u,i - z_c,i as a row over q
    S = np.zeros((4, n_q))
    S[:, :3] = -P
    S[:, 3:] = np.eye(4)
    # generalised force of a corner force F_i acting up on the body and down on the wheel
    body_inertia = np.array([MASS, PITCH_INERTIA, ROLL_INERTIA])
    minv = 1.0 / np.concatenate([body_inertia, UNSPRUNG])
    # J: q̈ contribution of a unit corner force (up on body, down on wheel): (7, 4)
    J = np.zeros((n_q, 4))
    J[:3] = P.T
    J[3:] = -np.eye(4)
    J *= minv[:, None]
    # springs: F_i = k_i s_i; tyres: T_i = k_t (r_i - z_u,i) up on the wheel
    # Corner forces F = k s from the springs, and ±k_b (s_L - s_R) from the anti-roll bars.
    stiffness = np.diag(SPRING)
    for axle, bar in enumerate(ANTI_ROLL):
        left, right = 2 * axle, 2 * axle + 1
        k_b = bar / (2 * HALF_TRACK) ** 2
        stiffness[np.ix_([left, right], [left, right])] += k_b * np.array([[1, -1], [-1, 1]])
    K = J @ stiffness @ S  # q̈ = J F
    tyre = np.zeros((n_q, n_q))
    tyre[3:, 3:] = -TYRE * np.diag(minv[3:])
    A = np.zeros((n_x, n_x))
    A[:n_q, n_q:] = np.eye(n_q)
    A[n_q:, :n_q] = K + tyre
    B = np.zeros((n_x, 7))
    B[n_q + 3 :, :4] = TYRE * np.diag(minv[3:])  # road r_i under wheel i
    for j, (x, y) in enumerate(LOADERS):  # downward loader force
        B[n_q : n_q + 3, 4 + j] = -np.array([1.0, x, y]) * minv[:3]
    # Outputs: spindle accelerations (4), travels (4), body accelerations at the corners (4).
    acc = A[n_q:]  # q̈ rows over the state, (7, 14)
    acc_u = B[n_q:]  # q̈ rows over the input
    C = np.zeros((12, n_x))
    D = np.zeros((12, 7))
    C[0:4] = acc[3:]
    D[0:4] = acc_u[3:]
    C[4:8, :n_q] = S
    C[8:12] = P @ acc[:3]
    D[8:12] = P @ acc_u[:3]
    geometry = (S, J, P)
    return A, B, C, D, geometry


def _channels(geometry) -> list[FeedbackChannel]:
    S, J, P = geometry
    n_q = 7
    out: list[FeedbackChannel] = []

    def injection(i: int) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """A corner force φ up on body i, down on wheel i: into q̈ and into the outputs."""
        s = np.zeros(2 * n_q)
        s[n_q:] = J[:, i]
        o = np.zeros(12)
        o[0:4] = J[3:, i]
        o[8:12] = P @ J[:3, i]
        return tuple(s), tuple(o)

    cl, ch = DAMPER_COMPRESSION
    rl, rh = DAMPER_REBOUND
    knee = DAMPER_KNEE
    damper = PiecewiseLinear(
        breakpoints=(-knee, 0.0, knee), slopes=(rh, rl, cl, ch), value_at_first=-rl * knee
    )
    bump = PiecewiseLinear(
        breakpoints=tuple(BUMP_GAP + BUMP_SEGMENT * j for j in range(3)),
        slopes=(0.0, *BUMP_RATES),
        value_at_first=0.0,
    )
    for i in range(4):
        s_inj, o_inj = injection(i)
        velocity = np.zeros(2 * n_q)
        velocity[n_q:] = S[i]
        travel = np.zeros(2 * n_q)
        travel[:n_q] = S[i]
        out.append(FeedbackChannel(damper, tuple(velocity), s_inj, None, o_inj))
        out.append(FeedbackChannel(bump, tuple(travel), s_inj, None, o_inj))
        # Tyre lift-off: the linear tyre pushes k_t δ (δ = r - z_u, compression up); below
        # -δ0 it would pull, so φ = -k_t (δ + δ0) there cancels it.
        d0 = _static_tyre_deflection(i)
        lift = PiecewiseLinear(breakpoints=(-d0,), slopes=(-TYRE, 0.0), value_at_first=0.0)
        deflection = np.zeros(2 * n_q)
        deflection[3 + i] = -1.0
        road = np.zeros(7)
        road[i] = 1.0
        wheel = np.zeros(2 * n_q)
        wheel[n_q + 3 + i] = 1.0 / UNSPRUNG[i]
        o = np.zeros(12)
        o[i] = 1.0 / UNSPRUNG[i]
        out.append(FeedbackChannel(lift, tuple(deflection), tuple(wheel), tuple(road), tuple(o)))
    return out


def seven_post(*, substeps: int = 1) -> SimulatedRig:
    """A mid-size passenger car on a 7-post rig (7 drives × 12 responses, 1 kHz).

    Inputs: the four wheel-pan displacements ``r_FL, r_FR, r_RL, r_RR`` (m) and the three
    aero-loader forces ``F_FL, F_FR, F_R`` (N, pulling the body down at ``LOADERS``).
    Outputs, what a 7-post lab measures: the four spindle (wheel) vertical accelerations
    (m/s²), the four damper travels (m, compression positive) and the body vertical
    accelerations above the four struts (m/s²).

    The plant is linear springs and tyres plus twelve static nonlinear channels (module
    docstring): asymmetric digressive dampers, progressive bump stops, tyre lift-off. Ride
    frequencies about 1.3 Hz (heave), 1.5 Hz (pitch), wheel hop 12-13 Hz. The rig's limits
    (:data:`LIMITS`) are attached.

    Parameters
    ----------
    substeps : int
        RK4 steps per 1 ms sample (one resolves the 13 Hz wheel hop to ~1e-8).

    Returns
    -------
    SimulatedRig
    """
    A, B, C, D, geometry = _linear_part()
    plant = Plant.lure(A, B, C, D, channels=_channels(geometry), fs=FS, substeps=substeps)
    return SimulatedRig(
        plant,
        name="seven post",
        input_names=(*(f"r_{c}" for c in CORNER_NAMES), "F_FL", "F_FR", "F_R"),
        input_units=("m",) * 4 + ("N",) * 3,
        output_names=(
            *(f"a_wheel_{c}" for c in CORNER_NAMES),
            *(f"s_{c}" for c in CORNER_NAMES),
            *(f"a_body_{c}" for c in CORNER_NAMES),
        ),
        output_units=("m/s^2",) * 4 + ("m",) * 4 + ("m/s^2",) * 4,
        limits=LIMITS,
    )


#: The identification drive's band, Hz.
IDENTIFICATION_BAND = (0.02, 40.0)
#: The identification drive's peak, as a fraction of the rig's stroke or rate limit: a road
#: load uses up to 0.9 of them (:func:`road_load`), and the car's dampers, bump stops and
#: tyres make a model identified at a lower level the tangent of a milder car. Chosen on the
#: acceptance matrix's 10 road loads (``benches/python/acceptance.py --benches seven_post``),
#: worst channel after 10 Newton updates, median / worst: -36.2 / -27.9 dB at 0.3 (the level
#: before), -39.7 / -28.1 at 0.7 and -40.4 / -24.5 at 0.85; the worst cases are the 30 dB
#: SNR ones at their floor, but for one rough road at 0.85 (-24.5, against -35.6 at 0.3 and
#: 0.7).
IDENTIFICATION_LEVEL = 0.7


def identification_drive(
    seconds: float,
    seed: int | np.random.Generator | None = 0,
    *,
    level: float = IDENTIFICATION_LEVEL,
) -> np.ndarray:
    """Independent band-limited noise on all seven actuators, ``(samples, 7)``: 0.02-40 Hz,
    each channel at ``level`` of its stroke or rate limit (whichever binds first), faded in
    and out over 1 s, so the whole operating range of the road load is excited, within the
    rig's limits (:data:`IDENTIFICATION_LEVEL`).

    The band reaches down to 0.02 Hz because a road load's aero and inertial loads (the
    downforce, the pitch and roll of braking and cornering) put a quarter of the suspension
    travel's energy below 0.1 Hz, where a model identified from 0.5 Hz up only guesses.
    From such a model the first Newton step overshot: on the 10 road loads of the
    acceptance matrix (``benches/python/acceptance.py --benches seven_post``) it was
    accepted on 5, and the worst channel ended at -34.8 / -14.6 dB (median / worst) after
    10 updates; identified from 0.02 Hz, the first step is accepted on all 10 and the
    worst channel ends at -37.2 / -27.4 dB (-74.5 / -71.9 dB on the noise-free rig).

    Parameters
    ----------
    seconds : float
    seed : int or Generator
    level : float
        Fraction of the limits, in (0, 1).

    Returns
    -------
    ndarray, shape (samples, 7)
    """
    level = positive_float(level, "level")
    if level >= 1:
        raise ParameterError(f"level must be below 1 (a fraction of the limits), got {level}")
    rng = rng_from(seed)
    n = int(round(positive_float(seconds, "seconds") * FS))
    sos = scipy.signal.butter(4, IDENTIFICATION_BAND, "bandpass", fs=FS, output="sos")
    x = scipy.signal.sosfiltfilt(sos, rng.standard_normal((n, 7)), axis=0)
    x = taper(x, FS, min(1.0, seconds / 10))
    peak = np.abs(x).max(axis=0) / np.asarray(LIMITS.max)
    rate = np.abs(np.diff(x, axis=0)).max(axis=0) * FS / np.asarray(LIMITS.max_rate)
    return x * (level / np.maximum(peak, rate))


def _smooth(rng: np.random.Generator, n: int, fs: float, cutoff: float) -> np.ndarray:
    """Unit-RMS random signal of n samples with content below ``cutoff`` Hz."""
    sos = scipy.signal.butter(2, cutoff, fs=fs, output="sos")
    x = scipy.signal.sosfiltfilt(sos, rng.standard_normal(n + int(4 * fs / cutoff)))
    x = x[int(2 * fs / cutoff) :][:n]
    return x / np.sqrt(np.mean(x**2))


def road_load(
    seconds: float,
    seed: int | np.random.Generator | None = 0,
    *,
    fs: float = FS,
    speed: tuple[float, float] = (12.0, 35.0),
    classes: tuple[str, ...] = ("A", "B", "C"),
    section: float = 400.0,
    coherence: float = 0.6,
    band: tuple[float, float] = (0.5, 30.0),
) -> np.ndarray:
    """The 7-post drive of a road load: ``(samples, 7)``, the wheel-pan profiles (m) and the
    aero-loader forces (N).

    The car drives a route at a speed that varies smoothly within ``speed`` (m/s), braking
    and accelerating at up to about 0.8 g and 0.3 g, through curves (lateral up to about
    0.5 g). The road is ISO 8608 (``G_d(n) = G_d(n0)(n/n0)⁻²``) with a class drawn per
    ``section`` metres from ``classes``; the left and right tracks share a common profile
    with weight ``coherence``; the rear wheels follow the front ones a wheelbase later. The
    wheel profiles are band-passed to ``band`` Hz at the wheel (what a rig reproduces). The
    loaders apply the aero downforce ``½ ρ C_z A v²`` (C_z A = 0.3 m²) and the pitch and roll
    moments of braking and cornering ``m h a`` about the CG, solved for the three loaders.
    Everything fades in and out over 2 s.

    Parameters
    ----------
    seconds : float
    seed : int or Generator
    fs : float
        Hz.
    speed : (float, float)
        Slowest and fastest speed, m/s.
    classes : tuple of str
        ISO 8608 classes the sections are drawn from.
    section : float
        Section length, m.
    coherence : float
        Weight of the common profile in [0, 1].
    band : (float, float)
        Hz, at the wheel.

    Returns
    -------
    ndarray, shape (samples, 7)
    """
    rng = rng_from(seed)
    fs = positive_float(fs, "fs")
    n = int(round(positive_float(seconds, "seconds") * fs))
    v, ax = _speed_profile(rng, n, fs, speed)
    distance = np.concatenate([[0.0], np.cumsum(v[:-1]) * (1.0 / fs)])
    road = _wheel_profiles(rng, distance, classes, section, coherence)
    sos = scipy.signal.butter(2, band, "bandpass", fs=fs, output="sos")
    road = scipy.signal.sosfiltfilt(sos, road, axis=0)
    # Lateral acceleration of curves: curvature from a smooth random heading rate.
    curvature = 0.5 * G / speed[1] ** 2 * np.tanh(1.5 * _smooth(rng, n, fs, 0.05))
    drive = _within_rig(np.hstack([road, _loader_forces(v, ax, v**2 * curvature)]), fs)
    ramp = min(2.0, seconds / 8)
    window = np.ones(n)
    r = int(ramp * fs)
    if r:
        edge = 0.5 - 0.5 * np.cos(np.pi * np.arange(r) / r)
        window[:r] = edge
        window[n - r :] = edge[::-1]
    return drive * window[:, None]


def _speed_profile(
    rng: np.random.Generator, n: int, fs: float, speed: tuple[float, float]
) -> tuple[np.ndarray, np.ndarray]:
    """Speed (m/s) and longitudinal acceleration (m/s²) over ``n`` samples, smooth within
    ``speed``, braking and accelerating at up to about 0.8 g."""
    dt = 1.0 / fs
    lo, hi = speed
    v = lo + (hi - lo) * (0.5 + 0.5 * np.tanh(_smooth(rng, n, fs, 0.02)))
    ax = np.gradient(v, dt)
    scale = min(1.0, 0.8 * G / max(1e-9, np.abs(ax).max()))
    # Keep the speed profile but limit its accelerations to what a car does.
    v = v.mean() + scale * (v - v.mean())
    return v, np.gradient(v, dt)


def _wheel_profiles(
    rng: np.random.Generator,
    distance: np.ndarray,
    classes: tuple[str, ...],
    section: float,
    coherence: float,
) -> np.ndarray:
    """The four wheels' ISO 8608 road heights (m) at the travelled ``distance`` (m),
    ``(samples, 4)``: FL, FR, RL, RR."""
    wheelbase = CG_TO_FRONT + CG_TO_REAR
    # Spatial road over the whole route (rear wheels start a wheelbase behind).
    dx = 0.02
    length = distance[-1] + wheelbase + 1.0
    m = int(np.ceil(length / dx)) + 1
    nfreq = np.fft.rfftfreq(m, dx)
    amp = np.zeros(nfreq.size)
    live = (nfreq >= 0.011) & (nfreq <= 10.0)
    amp[live] = np.sqrt(ISO8608_CLASSES["A"] * (nfreq[live] / 0.1) ** -2 / 2 * (1 / (m * dx)))

    def track() -> np.ndarray:
        phase = np.exp(2j * np.pi * rng.uniform(size=nfreq.size))
        return np.fft.irfft(amp * phase * m, n=m)

    common, left, right = track(), track(), track()
    a, b = np.sqrt(coherence), np.sqrt(1 - coherence)
    x_grid = np.arange(m) * dx - wheelbase
    sections = rng.choice(len(classes), size=int(length / section) + 2)
    levels = np.array([np.sqrt(ISO8608_CLASSES[c.upper()] / ISO8608_CLASSES["A"]) for c in classes])
    gain = levels[sections[((x_grid + wheelbase) / section).astype(int)]]
    # Sections blend over 20 m (a moving average), so no class change is a step.
    w = int(20.0 / dx)
    c = np.concatenate([[0.0], np.cumsum(np.pad(gain, (w // 2, w - w // 2), mode="edge"))])
    gain = (c[w:] - c[:-w])[: gain.size] / w
    profiles = {"L": gain * (a * common + b * left), "R": gain * (a * common + b * right)}
    wheels = []
    for offset, side in ((0.0, "L"), (0.0, "R"), (-wheelbase, "L"), (-wheelbase, "R")):
        wheels.append(np.interp(distance + offset, x_grid, profiles[side]))
    return np.column_stack(wheels)


def _loader_forces(v: np.ndarray, ax: np.ndarray, ay: np.ndarray) -> np.ndarray:
    """The three aero loaders' forces (N), ``(samples, 3)``: the downforce at speed ``v``
    (m/s) and the pitch and roll moments of accelerations ``ax``, ``ay`` (m/s²)."""
    fz = 0.5 * 1.2 * 0.3 * v**2
    # Load transfer: braking (ax < 0) presses the front down, a left turn (ay > 0) the
    # right side. Loader forces f (down) with Σ f = fz, Σ x f = pitch (front down) and
    # Σ y f = roll (left down).
    pitch = -MASS * CG_HEIGHT * ax
    roll = -MASS * CG_HEIGHT * ay
    geometry = np.array([[1.0] * 3, [x for x, _ in LOADERS], [y for _, y in LOADERS]])
    return np.linalg.solve(geometry, np.vstack([fz, pitch, roll])).T


def _within_rig(drive: np.ndarray, fs: float) -> np.ndarray:
    """``drive`` scaled, posts and loaders apart, within 90 % of the rig's stroke, velocity
    and force wherever the route asks for more."""
    for cols in (slice(0, 4), slice(4, 7)):
        use = max(
            np.abs(drive[:, cols]).max() / np.max(_LIMIT_MAX[cols]),
            np.abs(np.diff(drive[:, cols], axis=0)).max() * fs / np.max(_LIMIT_RATE[cols]),
        )
        if use > 0.9:
            drive[:, cols] *= 0.9 / use
    return drive
