"""A target beyond the rig's reach is flagged before run 1, from the model alone."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import scipy.signal

import dfid
from dfid import ParameterError, benches, ident, reach


@pytest.fixture(scope="module")
def quarter():
    b = benches.BENCHES["quarter_car"]
    rig = b.make()
    x = b.drive(rig, b.seconds, 1)
    return rig, ident.lstsq(x, rig.run(x), b.taps, fs=rig.fs, ridge=b.ridge)


def test_the_needed_drive_of_a_linear_fir_is_its_exact_drive():
    """Through an FIR the model knows exactly, the regularized inverse gives back the drive
    that made the target (to its damping, where the model is weak)."""
    rng = np.random.default_rng(0)
    taps = rng.standard_normal((2, 2, 64)) * np.exp(-np.arange(64) / 10)
    taps[0, 0, 0] += 3.0
    taps[1, 1, 0] += 3.0  # well conditioned at every line
    model = dfid.FirModel(taps, 1000.0)
    sos = scipy.signal.butter(4, 100.0, fs=1000.0, output="sos")
    u = scipy.signal.sosfiltfilt(sos, rng.standard_normal((20_000, 2)), axis=0)
    u *= signal_taper(u.shape[0])[:, None]
    u_needed = reach.needed_drive(model, model.simulate(u))
    err = np.sum((u_needed - u) ** 2, axis=0) / np.sum(u**2, axis=0)
    assert np.all(10 * np.log10(err) < -50), 10 * np.log10(err)


def signal_taper(k: int) -> np.ndarray:
    return dfid.signals.taper(np.ones((k, 1)), 1000.0, 0.5)[:, 0]


def test_a_target_within_reach_is_not_flagged_and_one_far_beyond_is(quarter):
    """The quarter car's lap targets, made by drives within limits set at their extremes:
    none is flagged; the same targets 4x over are, naming the input and the limit."""
    rig, model = quarter
    for seed in range(4):
        target, u0 = benches.lap_target(rig, seed=seed, return_drive=True)
        limits = dfid.DriveLimits(
            min=list(u0.min(axis=0)),
            max=list(u0.max(axis=0)),
            max_rate=list(np.abs(np.diff(u0, axis=0)).max(axis=0) * rig.fs),
        )
        with warnings.catch_warnings():
            warnings.simplefilter("error", reach.ReachWarning)
            within = reach.check(model, target, limits, names=rig.input_names)
        assert within.reachable
        assert max(within.ratios["min"].max(), within.ratios["max"].max()) < reach.MARGIN
        assert within.ratios["max_rate"].max() < reach.RATE_MARGIN
        with pytest.warns(reach.ReachWarning, match="beyond the drive limits") as told:
            beyond = reach.check(model, 4 * target, limits, names=rig.input_names)
        assert not beyond.reachable and beyond.worst > 3.0
        assert rig.input_names[0] in str(told[0].message) or rig.input_names[1] in str(
            told[0].message
        )


def test_an_offset_drive_is_judged_by_its_swing_about_the_window():
    """A preloaded actuator (-3.5 kN mean) within [-6 kN, -1 kN] needs no flag however far
    its mean is from zero; swinging past the window's half-width is flagged."""
    model = dfid.FirModel(np.eye(1)[:, :, None] * np.r_[1.0, 0.0][None, None, :], 1000.0)
    t = np.arange(10_000) / 1000.0
    swing = np.sin(2 * np.pi * 2 * t)[:, None]
    limits = dfid.DriveLimits(min=-6000.0, max=-1000.0)
    ok = reach.check(model, -3500.0 + 2000.0 * swing, limits, warn=False)
    assert ok.reachable
    np.testing.assert_allclose(ok.ratios["max"], 0.8, rtol=1e-3)
    far = reach.check(model, -3500.0 + 5000.0 * swing, limits, warn=False)
    assert not far.reachable and "max of -1000" in far.findings[-1]


def test_replicate_flags_an_unreachable_target_before_the_first_run(quarter):
    rig, model = quarter
    target, u0 = benches.lap_target(rig, seed=0, return_drive=True)
    peak = list(1.2 * np.abs(u0).max(axis=0))
    limits = dfid.DriveLimits(min=[-p for p in peak], max=peak)
    with pytest.warns(reach.ReachWarning), pytest.warns(dfid.ClipWarning):
        result = dfid.replicate(rig, 100 * target, dfid.NewtonILC(model), 2, limits=limits)
    assert result.reach is not None and not result.reach.reachable
    with warnings.catch_warnings():
        warnings.simplefilter("error", reach.ReachWarning)
        near = dfid.replicate(rig, target, dfid.NewtonILC(model), 1, limits=limits)
    assert near.reach is not None and near.reach.reachable
    assert dfid.replicate(rig, target, dfid.NewtonILC(model), 1).reach is None  # no limits


def test_bad_arguments_are_refused(quarter):
    _, model = quarter
    target = np.ones((100, 3))
    with pytest.raises(ParameterError, match="margin"):
        reach.check(model, target, dfid.DriveLimits(max=1.0), margin=0.5)
    with pytest.raises(ParameterError, match="ridge must be in"):
        reach.needed_drive(model, target, ridge=2.0)
    with pytest.raises(ParameterError, match="FirModel"):
        reach.needed_drive("model", target)
    assert reach.check(model, target, None).reachable
