from __future__ import annotations

import warnings

import numpy as np
import pytest

import dfid
from dfid import DriveLimitError, DriveLimits, benches, ident
from dfid.replicate import ConvergenceWarning, slice_mask

from conftest import FS


class SpyRig:
    """Wraps a rig and records every drive that reaches it."""

    def __init__(self, rig):
        self.rig = rig
        self.played = []
        for attr in (
            "fs",
            "n_inputs",
            "n_outputs",
            "input_names",
            "input_units",
            "output_names",
            "output_units",
        ):
            setattr(self, attr, getattr(rig, attr))

    def run(self, drive):
        self.played.append(np.array(drive))
        return self.rig.run(drive)


@pytest.fixture(scope="module")
def linear_setup(identification_drive):
    rig = benches.linear()
    model = ident.lstsq(identification_drive, rig.run(identification_drive), 1000, fs=FS)
    target, truth = benches.service_target(rig, return_drive=True)
    return rig, model, target, truth


def test_a_drive_over_the_limits_never_reaches_the_rig(linear_setup):
    rig, model, target, truth = linear_setup
    spy = SpyRig(rig)
    limits = DriveLimits(min=0.5 * truth.min(), max=1000.0)
    with pytest.raises(DriveLimitError, match="not played"):
        dfid.replicate(spy, target, dfid.NewtonILC(model), iterations=5, limits=limits, clip=False)
    assert len(spy.played) == 1  # the zero drive was fine, the first proposal was not
    for u in spy.played:
        assert not limits.violations(u, FS)


def test_proposals_are_clipped_by_default_with_one_warning(linear_setup):
    rig, model, target, truth = linear_setup
    spy = SpyRig(rig)
    limits = DriveLimits(min=0.8 * truth.min(), max_rate=2e6)
    with pytest.warns(dfid.ClipWarning, match="run 1's drive was clipped.*min") as caught:
        r = dfid.replicate(spy, target, dfid.NewtonILC(model), iterations=4, limits=limits)
    assert len(caught) == 1
    assert r.clipped == [1, 2, 3]
    for u in spy.played:
        assert not limits.violations(u, FS)
    assert spy.played[1].min() == pytest.approx(0.8 * truth.min())


def test_an_initial_drive_over_the_limits_is_refused_unless_clip_is_true(linear_setup):
    rig, model, target, truth = linear_setup
    limits = DriveLimits(min=0.8 * truth.min())
    for clip in ("updates", False):
        spy = SpyRig(rig)
        with pytest.raises(DriveLimitError, match="not played"):
            dfid.replicate(
                spy, target, dfid.NewtonILC(model), 3, drive=truth, limits=limits, clip=clip
            )
        assert not spy.played
    with pytest.warns(dfid.ClipWarning, match="run 0"):
        r = dfid.replicate(
            rig, target, dfid.NewtonILC(model), 2, drive=truth, limits=limits, clip=True
        )
    assert r.clipped[0] == 0
    with pytest.raises(dfid.ParameterError, match="clip"):
        dfid.replicate(rig, target, dfid.NewtonILC(model), 2, clip="always")


def test_rig_limits_are_used_when_none_are_given(linear_setup):
    rig, model, target, _ = linear_setup
    spy = SpyRig(rig)
    spy.limits = DriveLimits(max_rms=1.0)
    with pytest.raises(DriveLimitError, match="rms"):
        dfid.replicate(spy, target, dfid.PTFxLMS(model), iterations=3, clip=False)
    with pytest.warns(dfid.ClipWarning, match="rms"):
        r = dfid.replicate(spy, target, dfid.PTFxLMS(model), iterations=3)
    assert r.clipped and np.sqrt(np.mean(r.drive**2)) <= 1.0 + 1e-12


def test_time_slices_leave_the_drive_outside_bit_for_bit(linear_setup):
    rig, model, target, truth = linear_setup
    start = truth.copy()
    mask = slice_mask([(5.0, 7.0), (15.0, 20.0)], truth.shape[0], FS)
    start[mask] *= 0.5  # spoil the drive inside the slices only
    spoiled_target = target.copy()
    r = dfid.replicate(
        rig,
        spoiled_target,
        dfid.PTFxLMS(model),
        iterations=30,
        drive=start,
        slices=[(5.0, 7.0), (15.0, 20.0)],
    )
    np.testing.assert_array_equal(r.drive[~mask], start[~mask])
    assert r.nee_db[-1, 0] < r.nee_db[0, 0] - 20


def test_a_clip_inside_a_slice_leaves_the_drive_outside_bit_for_bit(linear_setup):
    # The clip shares a change out on both sides of a violation; near a slice's edge that
    # reached outside it, so a clipped proposal changed samples the slices promise to keep.
    rig, model, target, truth = linear_setup
    slices = [(5.0, 7.0), (15.0, 20.0)]
    mask = slice_mask(slices, truth.shape[0], FS)
    start = truth.copy()
    start[mask] *= 0.5
    rate = np.abs(np.diff(truth[:, 0]))[mask[1:]].max() * FS
    limits = DriveLimits(max_rate=0.5 * rate)  # the exact drive breaks it: the updates clip
    start = limits.clip(start, FS)
    spy = SpyRig(rig)
    with pytest.warns(dfid.ClipWarning):
        r = dfid.replicate(
            spy, target, dfid.NewtonILC(model), 4, drive=start, slices=slices, limits=limits
        )
    assert r.clipped
    for played in spy.played:
        np.testing.assert_array_equal(played[~mask], start[~mask])
        assert not limits.violations(played, FS)


def test_error_outside_the_slices_is_not_used(linear_setup):
    rig, model, target, truth = linear_setup
    mask = slice_mask([(5.0, 7.0)], truth.shape[0], FS)
    elsewhere = target.copy()
    elsewhere[~mask] += 0.01  # a target change outside the slice must not matter
    a = dfid.replicate(
        rig, target, dfid.PTFxLMS(model), iterations=3, drive=truth * 0.9, slices=[(5.0, 7.0)]
    )
    b = dfid.replicate(
        rig, elsewhere, dfid.PTFxLMS(model), iterations=3, drive=truth * 0.9, slices=[(5.0, 7.0)]
    )
    np.testing.assert_array_equal(a.drive, b.drive)


def test_relaxation_halves_the_step_and_never_lets_the_error_grow(linear_setup):
    rig, model, target, _ = linear_setup

    class TooBig(dfid.PTFxLMS):
        def start(self, *args, **kwargs):
            super().start(*args, **kwargs)
            self.mu = 3.0 * self.mu  # 1.5x the stability limit

    too_big = TooBig(model, safety=1.0)
    r = dfid.replicate(rig, target, too_big, iterations=15)
    assert r.relaxations and all(rel["factor"] == 0.5 for rel in r.relaxations)
    accepted = r.nee_db[r.accepted, 0]
    assert np.all(np.diff(accepted) <= 1e-12)
    assert accepted[-1] < accepted[0]
    assert not r.accepted.all()


def test_tolerance_stops_and_the_budget_warns(linear_setup):
    rig, model, target, _ = linear_setup
    r = dfid.replicate(rig, target, dfid.NewtonILC(model), iterations=10, tol_db=-60)
    assert r.success and r.status == 0 and r.runs <= 3
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        short = dfid.replicate(rig, target, dfid.PTFxLMS(model), iterations=3, tol_db=-100)
    assert short.status == 1 and not short.success
    assert any(issubclass(w.category, ConvergenceWarning) for w in caught)
    assert short.nee_db.shape == (3, 1) and short.max_abs_error.shape == (3, 1)


def test_callback_sees_every_run(linear_setup):
    rig, model, target, _ = linear_setup
    seen = []
    dfid.replicate(
        rig,
        target,
        dfid.PTFxLMS(model),
        iterations=4,
        callback=lambda run, info: seen.append((run, info["accepted"])),
    )
    assert [s[0] for s in seen] == [0, 1, 2, 3]


@pytest.mark.parametrize("at", [0, 1, 2])
def test_a_callback_stop_takes_effect_before_the_next_update_and_ramp_step(linear_setup, at):
    """The callback runs while the next drive is computed; its stop still ends the campaign
    at that run, against that run's level, whether or not the ramp steps up next."""
    rig, model, target, _ = linear_setup
    r = dfid.replicate(
        rig,
        target,
        dfid.PTFxLMS(model),
        iterations=6,
        ramp=[0.5, 0.5],
        callback=lambda run, info: run == at,
    )
    assert r.status == 3 and r.runs == at + 1
    np.testing.assert_allclose(r.error, r.levels[at] * target - r.response)


def test_bad_arguments(linear_setup):
    rig, model, target, _ = linear_setup
    with pytest.raises(dfid.ShapeError):
        dfid.replicate(rig, target[:, [0, 0]], dfid.PTFxLMS(model))
    with pytest.raises(dfid.ShapeError):
        dfid.replicate(rig, target, dfid.PTFxLMS(model), drive=np.zeros((10, 1)))
    with pytest.raises(dfid.ParameterError, match="slice"):
        dfid.replicate(rig, target, dfid.PTFxLMS(model), slices=[(30.0, 40.0)])
    with pytest.raises(dfid.ParameterError):
        dfid.replicate(rig, target, dfid.PTFxLMS(model), iterations=0)
    with pytest.raises(dfid.ParameterError):
        DriveLimits(min=1.0, max=0.0)


def test_newton_ilc_in_slices_with_the_full_error(linear_setup):
    rig, model, target, truth = linear_setup
    slices = [(5.0, 7.0), (15.0, 20.0)]
    mask = slice_mask(slices, truth.shape[0], FS)
    start = truth.copy()
    start[mask] *= 0.5
    method = dfid.NewtonILC(model, full_error=True)
    r = dfid.replicate(rig, target, method, iterations=6, drive=start, slices=slices)
    np.testing.assert_array_equal(r.drive[~mask], start[~mask])
    assert r.nee_db[r.accepted, 0].min() < -60
    assert np.abs(r.error[~mask]).max() < 1e-5  # m: no error bought just after the slices


def test_the_convergence_warning_points_at_the_users_call(linear_setup):
    from dfid import acoustic

    rig, model, target, _ = linear_setup
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        dfid.replicate(rig, target, dfid.PTFxLMS(model), iterations=2, tol_db=-100)
        acoustic.model_in_the_loop(rig, model, target, dfid.PTFxLMS(model), 2, tol_db=-100)
    files = {w.filename for w in caught if issubclass(w.category, ConvergenceWarning)}
    assert files == {__file__}


def test_a_model_made_for_another_rig_is_refused(linear_setup):
    from dfid import FirModel, ParameterError, ShapeError

    rig, model, target, _ = linear_setup
    faster = FirModel(model.taps, 2 * rig.fs)
    with pytest.raises(ParameterError, match="sampled at 2000 Hz but the rig at 1000 Hz"):
        dfid.replicate(rig, target, dfid.PTFxLMS(faster), iterations=2)
    wide = FirModel(np.concatenate([model.taps, model.taps], axis=1), rig.fs)
    with pytest.raises(ShapeError, match="1x2 but the rig needs 1x1"):
        dfid.replicate(rig, target, dfid.NewtonILC(wide), iterations=2)
    inverse = dfid.inverse.lstsq_inverse(model, 300, 100)
    slow = dfid.TimeILC(FirModel(inverse.taps, 500.0), 100)
    with pytest.raises(ParameterError, match="inverse is sampled at 500 Hz"):
        dfid.replicate(rig, target, slow, iterations=2)


class Delayed:
    """The linear bench behind a DAQ that starts acquiring ``delay`` samples late."""

    def __init__(self, rig, delay):
        self.rig, self.delay = rig, delay
        vars(self).update(dfid.rig.channels_of(rig))

    def run(self, drive):
        y = self.rig.run(drive)
        return np.vstack([np.zeros((self.delay, y.shape[1])), y[: y.shape[0] - self.delay]])


def test_a_measurement_that_lags_the_model_is_reported(linear_setup):
    from dfid import LagWarning

    rig, model, target, _ = linear_setup
    with pytest.warns(LagWarning, match=r"lags the model's prediction by \+12 samples"):
        dfid.replicate(Delayed(rig, 12), target, dfid.PTFxLMS(model), iterations=3)
    with warnings.catch_warnings():
        warnings.simplefilter("error", LagWarning)
        dfid.replicate(Delayed(rig, 0), target, dfid.PTFxLMS(model), iterations=3)
        late = Delayed(rig, 12)
        late.aligned = True  # a rig that says it aligns its measurements is taken at its word
        dfid.replicate(late, target, dfid.PTFxLMS(model), iterations=3)


def test_the_acoustic_loops_time_nee_scores_only_what_a_late_acquisition_recorded(linear_setup):
    # Aligned, a measurement 40 samples late ends in 40 samples it never recorded: scored
    # as zeros, they were the whole target's error there. The service target ends at rest,
    # so it is cut where its drive still plays (as a band-noise sound does).
    from dfid import acoustic

    rig, model, target, _ = linear_setup
    target = target[:20_000]
    nee = [
        acoustic.model_in_the_loop(
            Delayed(rig, delay), model, target, dfid.NewtonILC(model), 3, validate_every=2
        ).nee_db[-1, 0]
        for delay in (0, 40)
    ]
    assert max(nee) < -70, nee  # scored on the fill, the late one was -39 dB


def test_response_limits_warn_abort_and_are_checked():
    y = np.zeros((100, 2))
    y[40, 0], y[:, 1] = -3.0, 0.5
    limits = dfid.ResponseLimits(warn_peak=[2.0, 1.0], abort_peak=[4.0, 1.0], abort_rms=0.4)
    found = {(v.channel, v.kind, v.level): v for v in limits.violations(y)}
    assert set(found) == {(0, "peak", "warning"), (1, "rms", "abort")}
    assert found[(0, "peak", "warning")].sample == 40
    assert "over the abort level 0.4" in str(found[(1, "rms", "abort")])
    with pytest.raises(dfid.ParameterError, match="exceeds"):
        dfid.ResponseLimits(warn_peak=2.0, abort_peak=1.0)
    with pytest.raises(dfid.ParameterError, match="at least one"):
        dfid.ResponseLimits()
    with pytest.raises(dfid.ShapeError, match="3 values"):
        dfid.ResponseLimits(warn_rms=[1.0, 1.0, 1.0]).violations(y)


def test_an_abort_rejects_the_run_and_stops_and_reject_replays_it(linear_setup):
    rig, model, target, _ = linear_setup
    peak = float(np.abs(target).max())
    limits = dfid.ResponseLimits(warn_peak=0.5 * peak, abort_peak=0.95 * peak)
    with pytest.warns(dfid.ResponseWarning, match="run 1's response is over a warning level"):
        r = dfid.replicate(rig, target, dfid.NewtonILC(model), 6, response_limits=limits)
    assert r.status == 4 and r.message.startswith("aborted: run 1's response")
    assert list(r.accepted) == [True, False] and r.runs == 2
    assert r.response_events[0]["run"] == 1 and r.response_events[0]["aborts"]
    # Replayed with run 1 forced rejected, the loop goes on past it without checking it.
    again = dfid.replicate(rig, target, dfid.NewtonILC(model), 4, reject=[1])
    assert list(again.accepted)[:2] == [True, False] and again.status == 1
    assert again.nee_db[-1, 0] < -60


@pytest.mark.parametrize("method", ["newton", "pt"])
def test_a_ramp_converges_to_the_same_nee_as_no_ramp(identification_drive, method):
    rig = benches.mild_cubic()
    model = ident.lstsq(identification_drive, rig.run(identification_drive), 1000, fs=FS)
    target = benches.service_target(rig)
    ramp = [0.25, 0.5, 0.75, 1.0]
    runs = 9 if method == "newton" else 40
    plain = dfid.replicate(rig, target, dfid.methods.build(method, model), runs)
    seen = []
    ramped = dfid.replicate(
        rig,
        target,
        dfid.methods.build(method, model),
        runs + 3,  # three runs spent below full level
        ramp=ramp,
        callback=lambda run, info: seen.append(info["level"]),
    )
    np.testing.assert_array_equal(ramped.levels[:5], [0.25, 0.25, 0.5, 0.75, 1.0])
    assert seen == list(ramped.levels)
    # Each ramp run is scored against its own level's target, which it approaches.
    assert np.all(ramped.nee_db[1:4, 0] < -10)
    # The ramp costs no accuracy: within 1 dB, or both at the rounding floor (Newton's end
    # near -125 dB, where the last digits differ).
    floor = -110.0 if method == "newton" else -np.inf
    assert ramped.nee_db[-1, 0] <= max(plain.nee_db[-1, 0] + 1.0, floor)
    assert plain.nee_db[-1, 0] < (-100 if method == "newton" else -40)


def test_ramp_levels_are_checked(linear_setup):
    rig, model, target, _ = linear_setup
    for bad in ([0.5, 0.25], [0.0, 1.0], [1.5], []):
        with pytest.raises(dfid.ParameterError, match="ramp"):
            dfid.replicate(rig, target, dfid.NewtonILC(model), 3, ramp=bad)
