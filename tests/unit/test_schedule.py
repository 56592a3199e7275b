from __future__ import annotations

import numpy as np
import pytest
import scipy.signal

import dfid
from dfid import benches, ident
from dfid.methods import newton, schedule
from dfid.methods.schedule import ScheduledCorrection

from conftest import FS


def _hermite(z: np.ndarray, order: int) -> list[np.ndarray]:
    out = [np.ones_like(z), z, z**2 - 1, z**3 - 3 * z]
    return out[: order + 1]


def _literal_miss(filters: np.ndarray, z: np.ndarray, change: np.ndarray, order: int):
    """``Σ_j H_j * (He_j(z) Δy)`` path by path with scipy's lfilter."""
    n = change.shape[1]
    out = np.zeros_like(change)
    for j, he in enumerate(_hermite(z, order)):
        x = he * change
        for o in range(n):
            for i in range(n):
                out[:, o] += scipy.signal.lfilter(filters[o, j * n + i], [1.0], x[:, i])
    return out


@pytest.mark.parametrize("order", [1, 2, 3])
def test_the_fit_recovers_the_filters_and_the_correction_is_their_literal_sum(order):
    rng = np.random.default_rng(order)
    k, n, taps = 5000, 2, 6
    mean, std = np.array([0.3, -1.0]), np.array([2.0, 0.5])
    level = mean + std * rng.standard_normal((k, n))
    change = rng.standard_normal((k, n))
    truth = rng.standard_normal((n, (order + 1) * n, taps))
    miss = _literal_miss(truth, (level - mean) / std, change, order)
    fit = ScheduledCorrection(mean, std, order, taps, 1e-14, FS)
    left_db = fit.fit([(level, change, miss)])
    # The cross-check is only as exact as a fit to half a stretch from rest (its first
    # taps - 1 samples had a history).
    assert left_db < -25 and fit.gain == pytest.approx(1, abs=1e-3)
    np.testing.assert_allclose(fit.filters.taps, fit.gain * truth, rtol=0, atol=1e-9)
    # Applied block by block over a record longer than a block, at the midpoint schedule.
    long = schedule.BLOCK + 777
    response = mean + std * rng.standard_normal((long, n))
    error = rng.standard_normal((long, n))
    expected = error - _literal_miss(
        fit.gain * truth, (response + error / 2 - mean) / std, error, order
    )
    got = error.copy()
    fit.subtract(response, got)
    assert np.max(np.abs(got - expected)) <= 1e-9 * np.max(np.abs(expected))


def test_a_fit_that_does_not_carry_over_is_shrunk():
    rng = np.random.default_rng(5)
    k = 20_000
    level = rng.standard_normal((k, 1))
    change = rng.standard_normal((k, 1))
    truth = rng.standard_normal((1, 3, 4))
    signal = _literal_miss(truth, level, change, 2)
    for noise, low, high in ((0.0, 0.999, 1.0), (1.0, 0.9, 1.0), (1e3, 0.0, 0.05)):
        miss = signal + noise * np.std(signal) * rng.standard_normal((k, 1))
        fit = ScheduledCorrection(np.zeros(1), np.ones(1), 2, 4, 1e-9, FS)
        left_db = fit.fit([(level, change, miss)])
        assert low <= fit.gain <= high
        assert left_db <= 0
    # Pure noise: what is left of the miss is all of it (within the 0.05 the gain allows).
    assert left_db > -0.5


def test_nothing_is_corrected_before_a_fit():
    fit = ScheduledCorrection(np.zeros(1), np.ones(1), 2, 4, 1e-4, FS)
    error = np.arange(10.0)[:, None]
    fit.subtract(np.ones((10, 1)), error)
    np.testing.assert_array_equal(error, np.arange(10.0)[:, None])


def test_a_step_that_moved_one_half_of_its_stretch_is_no_correction():
    # A time-slice campaign's step can move the response in one half of the stretch only:
    # the other half's fit had no regressor, and the fit raised "the drive is all zeros".
    rng = np.random.default_rng(8)
    level, change = rng.standard_normal((2, 4000, 1))
    change[2000:] = 0.0
    miss = 0.3 * change
    fit = ScheduledCorrection(np.zeros(1), np.ones(1), 2, 4, 1e-4, FS)
    assert fit.fit([(level, change, miss)]) == 0.0
    assert fit.gain == 0.0 and fit.filters is None
    error = np.arange(10.0)[:, None]
    fit.subtract(np.ones((10, 1)), error)
    np.testing.assert_array_equal(error, np.arange(10.0)[:, None])


def test_a_long_change_is_fitted_where_it_moved_most(monkeypatch):
    monkeypatch.setattr(schedule, "FIT_SAMPLES", 1000)
    change = np.zeros((10_000, 1))
    change[6200:6900] = 1.0
    window = schedule._loudest(change, 1000)
    assert window.stop - window.start == 1000
    assert window.start <= 6200 and window.stop >= 6900
    assert schedule._loudest(change[:800], 1000) == slice(0, 800)


def _runs_to(r: dfid.ReplicationResult, level: float) -> int | None:
    reached = np.flatnonzero(np.max(r.nee_db, axis=1) <= level)
    return int(reached[0]) if reached.size else None


@pytest.mark.slow
@pytest.mark.filterwarnings("ignore::dfid.ConvergenceWarning")
@pytest.mark.parametrize("name", ["piecewise_linear", "mild_cubic", "harsh_cubic"])
def test_the_schedule_reaches_minus_50_db_in_four_runs_where_the_refit_alone_cannot(
    identification_drive, name
):
    rig = benches.BENCHES[name].make()
    model = ident.lstsq(identification_drive, rig.run(identification_drive), 1000, fs=FS)
    for seed in (1, 5):
        target = benches.lap_target(rig, seed)
        method = dfid.NewtonILC(model)
        scheduled = dfid.replicate(rig, target, method, 5, tol_db=-50)
        plain = dfid.replicate(rig, target, dfid.NewtonILC(model, schedule=0), 5, tol_db=-50)
        runs = _runs_to(scheduled, -50)
        assert runs is not None and runs <= 4
        assert _runs_to(plain, -50) is None or _runs_to(plain, -50) > runs
        # The first step has no run-to-run change to fit; every later fit explains the miss.
        fits = [h["schedule_db"] for h in method.history]
        assert fits[0] is None and all(f < -3 for f in fits[1:])


@pytest.mark.filterwarnings("ignore::dfid.ConvergenceWarning")
def test_a_rejected_run_drops_the_correction(identification_drive):
    # Fitted to one step, a correction a run overshot with did not carry over to the next
    # (on a 20-minute 7-post road's joins, kept, every later run was rejected).
    rig = benches.harsh_cubic()
    model = ident.lstsq(identification_drive, rig.run(identification_drive), 1000, fs=FS)
    target = benches.lap_target(rig, 1)
    kept, dropped = dfid.NewtonILC(model), dfid.NewtonILC(model)
    dfid.replicate(rig, target, kept, 5)
    r = dfid.replicate(rig, target, dropped, 5, reject=[3])
    assert not r.accepted[3]
    assert kept.history[3]["schedule_db"] < -3  # the run it ran on, kept, was explained
    assert all(h["schedule_db"] is None for h in dropped.history[3:])
    assert kept._schedule is not None and dropped._schedule is None


def test_schedule_options_are_checked():
    model = dfid.FirModel(np.ones((1, 1, 4)), FS)
    with pytest.raises(dfid.ParameterError, match="schedule"):
        dfid.NewtonILC(model, schedule=-1)
    with pytest.raises(dfid.ParameterError, match="schedule must be a whole number"):
        dfid.NewtonILC(model, schedule=1.5)
    with pytest.raises(dfid.ParameterError, match="schedule_taps"):
        dfid.NewtonILC(model, schedule_taps=0)
    assert dfid.NewtonILC(model).schedule_taps == 4
    wide = dfid.FirModel(np.ones((12, 7, 1000)), FS)
    assert dfid.NewtonILC(wide).schedule_taps == 4000 // 36


def test_a_step_is_taken_over_its_loudest_stretch_exactly(monkeypatch):
    monkeypatch.setattr(schedule, "FIT_SAMPLES", 1000)
    rng = np.random.default_rng(2)
    model = dfid.FirModel(rng.standard_normal((2, 3, 40)), FS)
    before = (rng.standard_normal((5000, 3)), rng.standard_normal((5000, 2)))
    after = (rng.standard_normal((5000, 3)), before[1] + rng.standard_normal((5000, 2)))
    after[1][3000:3400] *= 50  # where the response moved most
    fit = ScheduledCorrection(np.zeros(2), np.ones(2), 2, 8, 1e-6, FS)
    level, change, miss = fit.step(fit.stretch(before, after, model.n_taps - 1), model)
    rows = schedule._loudest(after[1] - before[1], 1000)
    assert rows.start <= 3000 and rows.stop >= 3400 and change.shape == (1000, 2)
    whole = after[1] - before[1] - model.simulate(after[0] - before[0])
    np.testing.assert_allclose(miss, whole[rows], rtol=0, atol=1e-12 * np.abs(whole).max())
    np.testing.assert_array_equal(change, (after[1] - before[1])[rows])
    np.testing.assert_array_equal(level, 0.5 * (before[1] + after[1])[rows])


def test_an_output_that_did_not_move_gets_no_filters_and_no_error():
    rng = np.random.default_rng(21)
    k, n, taps, order = 5000, 2, 6, 2
    mean, std = np.zeros(n), np.ones(n)
    level = rng.standard_normal((k, n))
    change = rng.standard_normal((k, n))
    change[:, 1] = 0.0  # a channel the step left alone (or a dead sensor)
    truth = rng.standard_normal((n, (order + 1) * n, taps))
    truth[:, 1::n] = 0.0
    miss = _literal_miss(truth, level, change, order)
    fit = ScheduledCorrection(mean, std, order, taps, 1e-12, FS)
    fit.fit([(level, change, miss)])
    np.testing.assert_allclose(fit.filters.taps / fit.gain, truth, atol=1e-8)


class _Swaying:
    """A linear rig whose gain sways in time: a tangent no measured level follows."""

    n_inputs = n_outputs = 2
    fs = FS

    def __init__(self, plant: dfid.FirModel) -> None:
        self.plant = plant

    def run(self, drive: np.ndarray) -> np.ndarray:
        t = np.arange(drive.shape[0]) / FS
        return self.plant.simulate(drive) * (1 + 0.3 * np.sin(2 * np.pi * 1.7 * t))[:, None]


def _swaying_case() -> tuple[dfid.FirModel, _Swaying, np.ndarray]:
    """The rig's plant (an exact model but for the sway), the rig and a reachable target."""
    rng = np.random.default_rng(3)
    taps = np.zeros((2, 2, 40))
    taps[:, :, :8] = rng.standard_normal((2, 2, 8)) * np.exp(-np.arange(8) / 3)
    plant = dfid.FirModel(taps, FS)
    rig = _Swaying(plant)
    drive = np.column_stack([np.sin(np.arange(4000) * f) for f in (0.013, 0.031)])
    return plant, rig, rig.run(drive + 0.3 * np.roll(drive, 200, axis=0))


@pytest.mark.filterwarnings("ignore::dfid.ConvergenceWarning")
def test_a_correction_that_explains_nothing_twice_in_a_row_is_dropped(monkeypatch):
    plant, rig, target = _swaying_case()
    # An idle fit explains less than SCHEDULE_IDLE_DB; a useful one between idle ones
    # starts the count again.
    idle = newton.SCHEDULE_IDLE_DB / 2
    script = iter([-3.0, idle, -0.5, idle, idle])
    calls = []

    def scripted(self, steps):
        calls.append(len(steps))
        return next(script)

    monkeypatch.setattr(schedule.ScheduledCorrection, "fit", scripted)
    monkeypatch.setattr(schedule.ScheduledCorrection, "subtract", lambda self, y, e: None)
    method = dfid.NewtonILC(plant)
    dfid.replicate(rig, target, method, 9)
    fits = [h["schedule_db"] for h in method.history]
    assert newton.SCHEDULE_PATIENCE == 2
    assert fits[:6] == [None, -3.0, idle, -0.5, idle, idle]
    assert len(fits) > 6 and all(f is None for f in fits[6:])
    assert len(calls) == 5  # never fitted again


@pytest.mark.filterwarnings("ignore::dfid.ConvergenceWarning")
def test_on_a_swaying_rig_the_correction_ends_dropped():
    plant, rig, target = _swaying_case()
    method = dfid.NewtonILC(plant)
    result = dfid.replicate(rig, target, method, 8)
    fits = [h["schedule_db"] for h in method.history]
    assert fits[-1] is None and any(f is not None for f in fits)
    assert result.nee_db.max(axis=1)[-1] < -60
