"""DriveLimits.clip: the least-squares nearest drive within the amplitude and rate limits,
checked against scipy's bounded least squares and SLSQP on the same data."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import lsq_linear, minimize

import dfid

FS = 1000.0


def nearest_by_bvls(y: np.ndarray, step: float) -> np.ndarray:
    """Rate limit only: u = cumsum(z) with |z[1:]| ≤ step is a bounded least-squares problem."""
    n = y.size
    lower = np.r_[-np.inf, np.full(n - 1, -step)]
    fit = lsq_linear(np.tril(np.ones((n, n))), y, bounds=(lower, -lower), method="bvls", tol=1e-14)
    return np.cumsum(fit.x)


def nearest_by_slsqp(y: np.ndarray, lo: float, hi: float, step: float) -> np.ndarray:
    d = np.diff(np.eye(y.size), axis=0)
    rate = [
        {"type": "ineq", "fun": lambda u: step - d @ u, "jac": lambda u: -d},
        {"type": "ineq", "fun": lambda u: step + d @ u, "jac": lambda u: d},
    ]
    fit = minimize(
        lambda u: 0.5 * np.sum((u - y) ** 2),
        np.zeros_like(y),
        jac=lambda u: u - y,
        bounds=[(lo, hi)] * y.size,
        constraints=rate,
        method="SLSQP",
        options={"ftol": 1e-15, "maxiter": 2000},
    )
    return fit.x


@pytest.mark.parametrize("seed", range(4))
def test_the_rate_clip_is_the_least_squares_nearest_drive(seed):
    rng = np.random.default_rng(seed)
    y = rng.standard_normal((400, 2)).cumsum(axis=0)
    rate = np.array([500.0, 1200.0])  # per second: steps of 0.5 and 1.2 at FS
    got = dfid.DriveLimits(max_rate=rate).clip(y, FS)
    steps = rate / FS * (1 - 1e-9)
    for ch in range(2):
        assert np.sum(np.abs(np.diff(y[:, ch])) > steps[ch]) > 20  # many steps are cut
        want = nearest_by_bvls(y[:, ch], steps[ch])
        np.testing.assert_allclose(got[:, ch], want, rtol=0, atol=1e-9 * np.abs(y).max())


@pytest.mark.parametrize("seed", range(3))
def test_with_the_stroke_too_the_clip_is_the_nearest_drive(seed):
    rng = np.random.default_rng(10 + seed)
    y = 0.5 * rng.standard_normal(80).cumsum()
    lo, hi, step = -1.5, 2.0, 0.4
    limits = dfid.DriveLimits(min=lo, max=hi, max_rate=step * FS / (1 - 1e-9))
    got = limits.clip(y[:, None], FS)[:, 0]
    assert (y < lo).any() or (y > hi).any()
    want = nearest_by_slsqp(y, lo, hi, step)
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-7)
    assert np.sum((got - y) ** 2) <= np.sum((want - y) ** 2) + 1e-12


def test_a_step_becomes_the_nearest_ramp_shared_out_on_both_sides():
    y = np.r_[np.zeros(50), np.ones(50)][:, None]
    got = dfid.DriveLimits(max_rate=400.0 / (1 - 1e-9)).clip(y, FS)[:, 0]
    # min u₄₉² + (1 - u₅₀)² with u₅₀ - u₄₉ ≤ 0.4: the jump of 1 eased by 0.3 either side.
    np.testing.assert_allclose(got[48:52], [0.0, 0.3, 0.7, 1.0], atol=1e-12)
    np.testing.assert_array_equal(got[:48], 0.0)
    np.testing.assert_array_equal(got[52:], 1.0)


def test_samples_away_from_any_violation_are_kept_bit_for_bit():
    rng = np.random.default_rng(3)
    t = np.arange(20000) / FS
    y = np.column_stack([0.05 * np.sin(2 * np.pi * 1.3 * t), 0.02 * rng.standard_normal(t.size)])
    y[5000:5003, 0] += 0.2  # a spike over the stroke and the rate
    limits = dfid.DriveLimits(min=-0.1, max=0.1, max_rate=2.0)
    got = limits.clip(y, FS)
    limits.check(got, FS)  # rounded, the clipped steps still pass
    changed = np.flatnonzero(got[:, 0] != y[:, 0])
    assert changed.min() > 4900 and changed.max() < 5100
    # the noise channel breaks the rate all over; each change is nearer than the causal one
    causal = y[:, 1].copy()
    for k in range(1, t.size):
        causal[k] = np.clip(causal[k], causal[k - 1] - 0.002, causal[k - 1] + 0.002)
    assert np.sum((got[:, 1] - y[:, 1]) ** 2) < 0.9 * np.sum((causal - y[:, 1]) ** 2)


def test_a_rate_far_below_the_signals_ends_near_its_mean_and_passes():
    y = np.random.default_rng(5).standard_normal((200_000, 1))
    limits = dfid.DriveLimits(min=-0.5, max=0.5, max_rate=1e-3)
    got = limits.clip(y, FS)
    limits.check(got, FS)
    assert abs(got.mean() - y.mean()) < 0.05


def test_check_channels_takes_one_value_or_one_per_channel():
    limits = dfid.DriveLimits(min=[-1.0, -2.0], max=3.0, max_rate=[5.0, 6.0])
    limits.check_channels(2)
    with pytest.raises(dfid.ShapeError, match="min has 2 values but the drive has 3 channels"):
        limits.check_channels(3)
    dfid.DriveLimits(max=3.0).check_channels(7)


def test_a_drive_clipped_to_the_rms_limit_passes_its_check():
    """Scaled to the RMS limit exactly, half of these drives rounded a hair above it and the
    clipped drive was refused."""
    rng = np.random.default_rng(5)
    for _ in range(200):
        limits = dfid.DriveLimits(max_rms=rng.uniform(0.1, 1.0))
        drive = rng.uniform(1, 100) * rng.standard_normal((int(rng.integers(2, 300)), 2))
        got = limits.clip(drive, FS)
        limits.check(got, FS)
        np.testing.assert_allclose(np.sqrt(np.mean(got**2, axis=0)), limits.max_rms, rtol=1e-8)
