"""The 7-post vehicle against an independent integration of its equations of motion, and its
road load against the rig's limits."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import dfid
from dfid import DriveLimitError, benches
from dfid import seven_post as sp


def damper(v: float) -> float:
    (cl, ch), (rl, rh), knee = sp.DAMPER_COMPRESSION, sp.DAMPER_REBOUND, sp.DAMPER_KNEE
    if v >= 0:
        return cl * min(v, knee) + ch * max(v - knee, 0.0)
    return rl * max(v, -knee) + rh * min(v + knee, 0.0)


def bump(s: float) -> float:
    force, edge = 0.0, sp.BUMP_GAP
    for j, rate in enumerate(sp.BUMP_RATES):
        top = edge + sp.BUMP_SEGMENT if j < len(sp.BUMP_RATES) - 1 else np.inf
        force += rate * max(0.0, min(s, top) - edge)
        edge = top
    return force


def reference(drive: np.ndarray) -> tuple[np.ndarray, int]:
    """The 7-DOF car written out by hand, integrated by DOP853 sample by sample (inputs
    held): the outputs at the start of each sample, and the samples with a wheel in the air."""
    corners = np.array(sp.CORNERS)
    static = np.array([sp._static_tyre_deflection(i) for i in range(4)])
    track = 2 * sp.HALF_TRACK
    bars = [sp.ANTI_ROLL[0] / track**2] * 2 + [sp.ANTI_ROLL[1] / track**2] * 2
    partner = [1, 0, 3, 2]

    def forces(q, dq, u):
        zc = q[0] + corners[:, 0] * q[1] + corners[:, 1] * q[2]
        vc = dq[0] + corners[:, 0] * dq[1] + corners[:, 1] * dq[2]
        s, v = q[3:] - zc, dq[3:] - vc
        f = np.array(
            [
                sp.SPRING[i] * s[i] + bars[i] * (s[i] - s[partner[i]]) + damper(v[i]) + bump(s[i])
                for i in range(4)
            ]
        )
        tyre = sp.TYRE * np.maximum(u[:4] - q[3:], -static)  # no pull once lifted off
        return f, tyre, s

    def accel(q, dq, u):
        f, tyre, _ = forces(q, dq, u)
        body = np.array([f.sum(), corners[:, 0] @ f, corners[:, 1] @ f])
        for j, (x, y) in enumerate(sp.LOADERS):
            body -= u[4 + j] * np.array([1.0, x, y])
        body /= [sp.MASS, sp.PITCH_INERTIA, sp.ROLL_INERTIA]
        wheels = (tyre - f) / np.array(sp.UNSPRUNG)
        return np.concatenate([body, wheels])

    x = np.zeros(14)
    out, lifted = [], 0
    for u in drive:
        q, dq = x[:7], x[7:]
        lifted += int(np.any(u[:4] - q[3:] < -static))
        a = accel(q, dq, u)
        _, _, s = forces(q, dq, u)
        body = a[0] + corners[:, 0] * a[1] + corners[:, 1] * a[2]
        out.append(np.concatenate([a[3:], s, body]))
        sol = solve_ivp(
            lambda _t, z, u=u: np.concatenate([z[7:], accel(z[:7], z[7:], u)]),
            (0.0, 1.0 / sp.FS),
            x,
            method="DOP853",
            rtol=1e-10,
            atol=1e-13,
        )
        x = sol.y[:, -1]
    return np.array(out), lifted


@pytest.fixture(scope="module")
def rig():
    return sp.seven_post()


def test_shapes_names_units_and_limits(rig):
    assert (rig.n_inputs, rig.n_outputs, rig.fs) == (7, 12, 1000.0)
    assert rig.input_units == ("m",) * 4 + ("N",) * 3
    assert rig.output_names[4:8] == ("s_FL", "s_FR", "s_RL", "s_RR")
    too_far = np.zeros((100, 7))
    too_far[50:, 0] = 0.2  # a 20 cm step: over the stroke and the velocity
    with pytest.raises(DriveLimitError):
        rig.run(too_far)


def test_ride_and_wheel_hop_frequencies(rig):
    modes = np.sort(np.abs(np.linalg.eigvals(rig.plant.A)) / (2 * np.pi))[::2]
    body, wheels = modes[:3], modes[3:]
    assert np.all((body > 1.0) & (body < 2.5)), body  # heave, pitch, roll
    assert np.all((wheels > 11) & (wheels < 15)), wheels


@pytest.mark.slow
def test_equals_an_independent_integration_through_every_nonlinearity(rig):
    fs, n = sp.FS, 1500
    t = np.arange(n) / fs
    drive = np.zeros((n, 7))
    # A 4 cm bump under the front left at speed, a 6 cm drop under the rear right (lift-off),
    # a fast heave that drives the dampers past their knees and the bump stops in.
    drive[:, 0] = 0.04 * np.exp(-(((t - 0.3) / 0.02) ** 2))
    drive[:, 3] = -0.06 * (1 - np.cos(np.pi * np.clip((t - 0.6) / 0.05, 0, 1))) / 2
    drive[:, 1] = 0.05 * np.sin(2 * np.pi * 3 * (t - 0.9)) * (t > 0.9)
    drive[:, 4:6] = 6e3 * np.sin(2 * np.pi * 1.5 * t)[:, None]
    y = rig.run(drive)
    ref, lifted = reference(drive)
    scale = np.abs(ref).max(axis=0)
    # RK4 at one step per sample with the kinks located: within 1e-4 of each channel's peak.
    assert np.all(np.abs(y - ref).max(axis=0) / scale < 1e-4)
    fine = sp.seven_post(substeps=8).run(drive)
    assert np.all(np.abs(fine - ref).max(axis=0) / scale < 1e-5)
    # The case exercised every nonlinearity.
    s = ref[:, 4:8]
    assert s.max() > sp.BUMP_GAP + 2 * sp.BUMP_SEGMENT
    v = np.diff(s, axis=0) * fs
    assert v.max() > sp.DAMPER_KNEE and v.min() < -sp.DAMPER_KNEE
    assert lifted > 10


def test_the_service_target_is_exact_within_the_limits(rig):
    target, drive = benches.service_target(rig, seconds=20.0, seed=3, return_drive=True)
    assert target.shape == (20_000, 12) and drive.shape == (20_000, 7)
    sp.LIMITS.check(drive, rig.fs)
    np.testing.assert_array_equal(rig.run(drive), target)
    # Wheelbase delay: the rear pans replay the front ones about L / v later.
    lag = np.argmax(np.correlate(drive[:4000, 2], drive[:4000, 0], "full")) - 3999
    assert 40 < lag < 300
    # Load transfer: the aero loaders carry braking/cornering moments of kN size.
    assert 500 < np.abs(drive[:, 4:]).max() < 8e3


def test_the_identification_drive_peaks_at_its_level_of_the_binding_limit():
    drive = sp.identification_drive(20.0, seed=3)
    peak = np.abs(drive).max(axis=0) / np.asarray(sp.LIMITS.max)
    rate = np.abs(np.diff(drive, axis=0)).max(axis=0) * sp.FS / np.asarray(sp.LIMITS.max_rate)
    np.testing.assert_allclose(np.maximum(peak, rate), sp.IDENTIFICATION_LEVEL, rtol=1e-12)
    half = sp.identification_drive(20.0, seed=3, level=sp.IDENTIFICATION_LEVEL / 2)
    np.testing.assert_allclose(half, drive / 2, rtol=1e-12, atol=1e-15)
    sp.LIMITS.check(drive, sp.FS)
    for level in (1.0, 0.0, -0.5):
        with pytest.raises(dfid.ParameterError, match="level"):
            sp.identification_drive(5.0, seed=3, level=level)
