from __future__ import annotations

import numpy as np
import pytest

import dfid
from dfid import benches, ident
from dfid.outcome import slice_mask

from conftest import FS


@pytest.fixture(scope="module")
def setups(identification_drive):
    out = {}
    for name in ("linear", "piecewise_linear", "mild_cubic", "harsh_cubic"):
        rig = getattr(benches, name)()
        model = ident.lstsq(identification_drive, rig.run(identification_drive), 1000, fs=FS)
        out[name] = rig, model, benches.service_target(rig)
    return out


@pytest.mark.slow
@pytest.mark.parametrize("name", ["linear", "piecewise_linear", "mild_cubic"])
def test_newton_ilc_reaches_minus_60_db_within_10_runs(setups, name):
    rig, model, target = setups[name]
    r = dfid.replicate(rig, target, dfid.NewtonILC(model, refine=name != "linear"), iterations=10)
    assert r.nee_db[r.accepted].min() <= -60


def test_one_newton_step_inverts_an_exact_linear_model(setups):
    rig, model, target = setups["linear"]
    r = dfid.replicate(rig, target, dfid.NewtonILC(model, refine=False, memory=0), iterations=2)
    assert r.nee_db[1, 0] < -70


@pytest.mark.slow
def test_the_safeguard_never_ends_a_run_above_where_it_started(setups):
    rig, model, target = setups["harsh_cubic"]
    r = dfid.replicate(rig, target, dfid.NewtonILC(model, refine=True), iterations=12)
    accepted = r.nee_db[r.accepted, 0]
    assert np.all(np.diff(accepted) <= 1e-12)
    assert accepted[-1] < -25


def test_cg_solves_the_normal_equations(setups):
    rig, model, target = setups["linear"]
    m = dfid.NewtonILC(model, ridge=1e-4)
    m.start(target, FS)
    rhs = m.op.adjoint(target)
    x, iterations, residual, _ = m.solve(rhs)
    lhs = m.op.normal(x) + m.lam * x
    assert np.linalg.norm(lhs - rhs) <= 1e-7 * np.linalg.norm(rhs)
    assert residual <= 1e-8 and iterations < 100


def test_anderson_from_the_gram_matrix_equals_the_stacked_least_squares():
    from dfid.methods.anderson import SecantHistory

    rng = np.random.default_rng(0)
    secants = SecantHistory(3)
    secants.du = [rng.standard_normal((500, 1)).astype(np.float32) for _ in range(3)]
    secants.df = [rng.standard_normal((500, 1)).astype(np.float32) for _ in range(3)]
    f = rng.standard_normal((500, 1))
    dF = np.hstack(secants.df).astype(float)
    dU = np.hstack(secants.du).astype(float)
    gamma, *_ = np.linalg.lstsq(dF, f.ravel(), rcond=1e-10)
    got = secants.correction(f).ravel()
    np.testing.assert_allclose(got, (dU + dF) @ gamma, rtol=1e-6, atol=1e-6)


def test_the_secant_history_keeps_memory_differences():
    rng = np.random.default_rng(1)
    model = dfid.FirModel(rng.standard_normal((1, 1, 8)) * 0.1, FS)
    m = dfid.NewtonILC(model, refine=False, memory=2)
    target = rng.standard_normal((400, 1))
    m.start(target, FS)
    u = np.zeros((400, 1))
    for _ in range(4):
        y = model.simulate(u) + 0.01 * model.simulate(u) ** 3
        u = m.update(u, y, target - y)
    secants = m._secants
    assert len(secants.du) == len(secants.df) == 2 and secants.du[0].dtype == np.float32
    m.relax(0.5)
    assert secants.last is None and not secants.df


@pytest.mark.slow
@pytest.mark.parametrize("name,runs,goal", [("mild_cubic", 10, -55.0), ("harsh_cubic", 20, -50.0)])
def test_defaults_replicate_a_held_out_lap_with_an_lms_model(
    identification_drive, name, runs, goal
):
    # The case: a lap target that is not service_target and an LMS model; the old
    # defaults (no refinement) ended at -27 dB on the mild cubic.
    rig = benches.BENCHES[name].make()
    model = ident.lms(
        identification_drive, rig.run(identification_drive), 1000, fs=FS, passes=100, safety=0.1
    )
    target = benches.lap_target(rig, 100)
    r = dfid.replicate(rig, target, dfid.NewtonILC(model), runs + 1)
    # (That accepted runs never get worse holds by the acceptance rule: no test of it.)
    assert r.nee_db[r.accepted, 0][-1] <= goal


class Overshooting:
    """A linear rig whose gain is 2.5 times its model's: a full Newton step overshoots."""

    def __init__(self, rig):
        self.rig = rig
        self.__dict__.update(dfid.rig.channels_of(rig))

    def run(self, drive):
        return 2.5 * self.rig.run(drive)


def test_a_rejected_run_refits_the_model_and_keeps_the_step(setups):
    rig, model, target = setups["linear"]
    loud = Overshooting(rig)
    m = dfid.NewtonILC(model)
    r = dfid.replicate(loud, target, m, iterations=4)
    # Run 1 (the model's full step) lands at 2.5x the target: rejected; the refit learns the
    # gain from that overshoot, so run 2 inverts the rig without halving α.
    assert list(r.accepted) == [True, False, True, True]
    assert m.alpha == 1.0
    assert r.nee_db[2, 0] < -40
    halved = dfid.NewtonILC(model, refine=False, memory=0)
    h = dfid.replicate(loud, target, halved, iterations=4)
    assert halved.alpha == 0.5
    assert h.nee_db[2, 0] == pytest.approx(20 * np.log10(0.25), abs=0.5)  # 1 - 0.5 * 2.5


def test_a_later_rejection_halves_the_step(setups):
    _, model, target = setups["linear"]
    m = dfid.NewtonILC(model)
    m.start(target, FS)
    u = np.zeros_like(target[:, :1])
    m.update(u, np.zeros_like(target), target)
    m.rejected(u + 1.0, target)
    m.relax(0.5)
    assert m.alpha == 1.0
    m.update(u, np.zeros_like(target), target)
    m.rejected(u + 2.0, target)
    m.relax(0.5)
    assert m.alpha == 0.5


def test_a_refit_from_the_last_two_steps_runs_and_converges(setups):
    # Each step's miss comes from its own record (the two were once one record too long for
    # the operator: a ShapeError on the third run).
    rig, model, target = setups["mild_cubic"]
    r = dfid.replicate(rig, target, dfid.NewtonILC(model, refine_runs=2), iterations=6)
    assert r.runs == 6
    assert r.nee_db[r.accepted].min() <= -60


def _dense(taps: np.ndarray, k: int) -> np.ndarray:
    """The block-Toeplitz matrix of an FIR model over k samples from rest, (k N, k M)."""
    n, m, q = taps.shape
    g = np.zeros((k, n, k, m))
    for t in range(k):
        for j in range(min(q, t + 1)):
            g[t, :, t - j, :] = taps[:, :, j]
    return g.reshape(k * n, k * m)


def _plain_newton(model, target, ridge, penalize, mask=None):
    """Gauss-Newton without refits or secants, each step solved to round-off, started (and
    planning within the limits its ``bound`` is given)."""
    m = dfid.NewtonILC(
        model,
        plan_limits=True,
        refine=False,
        memory=0,
        ridge=ridge,
        cg_tol=1e-13,
        cg_reduction=0,
        penalize=penalize,
    )
    m.start(target, FS, mask)
    return m


@pytest.mark.parametrize("penalize", ["drive", "step"])
def test_a_newton_step_is_the_literal_regularized_least_squares_step(penalize):
    rng = np.random.default_rng(8)
    k = 120
    model = dfid.FirModel(rng.standard_normal((2, 2, 6)) * [[[1.0]], [[30.0]]], FS)
    target = model.simulate(rng.standard_normal((k, 2)) * [1.0, 0.01])
    m = _plain_newton(model, target, 1e-3, penalize)
    u = rng.standard_normal((k, 2)) * 0.01
    y = model.simulate(u)
    g = _dense(m.weighted.taps, k)
    v = (u / m.scale).ravel()
    rhs = g.T @ ((target - y) * m.weights).ravel()
    if penalize == "drive":
        rhs -= m.lam * v
    step = np.linalg.solve(g.T @ g + m.lam * np.eye(2 * k), rhs)
    literal = (v + step).reshape(k, 2) * m.scale
    got = m.update(u, y, target - y)
    np.testing.assert_allclose(got, literal, rtol=0, atol=1e-9 * np.abs(literal).max())


def test_the_drive_penalty_converges_to_the_regularized_inverse_and_stays():
    rng = np.random.default_rng(9)
    k = 100
    model = dfid.FirModel(rng.standard_normal((1, 2, 5)), FS)
    target = model.simulate(rng.standard_normal((k, 2)))
    m = _plain_newton(model, target, 1e-2, "drive")
    g = _dense(m.weighted.taps, k)
    v = np.linalg.solve(g.T @ g + m.lam * np.eye(2 * k), g.T @ (target * m.weights).ravel())
    fixed = v.reshape(k, 2) * m.scale
    u = np.zeros((k, 2))
    for _ in range(2):  # one step from rest reaches it; the next stays
        y = model.simulate(u)
        u = m.update(u, y, target - y)
        np.testing.assert_allclose(u, fixed, rtol=0, atol=1e-9 * np.abs(fixed).max())
    # The point of the penalty: the drive does not wander in what the rig does not see.
    # Two drives that differ by a null component give the same next drive.
    null = np.linalg.svd(g)[2][-1].reshape(k, 2) * m.scale  # a direction the rig barely sees
    shifted = fixed + null
    y = model.simulate(shifted)
    pulled = m.update(shifted, y, target - y)
    assert np.linalg.norm((pulled - fixed) / m.scale) < 0.1 * np.linalg.norm(null / m.scale)


def test_the_schedule_is_fitted_to_the_last_two_steps(setups, monkeypatch):
    from dfid.methods import schedule

    rig, model, target = setups["mild_cubic"]
    seen = []
    fit = schedule.ScheduledCorrection.fit

    def spy(self, steps):
        seen.append([change.copy() for _, change, _ in steps])
        return fit(self, steps)

    monkeypatch.setattr(schedule.ScheduledCorrection, "fit", spy)
    method = dfid.NewtonILC(model, schedule_runs=2)
    r = dfid.replicate(rig, target, method, iterations=4, progress=False)
    assert [len(s) for s in seen] == [1, 2, 2][: len(seen)] and len(seen) >= 2
    assert all(r.accepted)
    assert len(method._stretches) == 1  # only what the next fit reuses is held
    for before, after in zip(seen, seen[1:], strict=False):  # each keeps the latest of the last
        np.testing.assert_array_equal(after[0], before[-1])


def test_the_drive_penalty_inside_time_slices_is_the_literal_masked_step():
    rng = np.random.default_rng(1)
    k = 120
    model = dfid.FirModel(rng.standard_normal((2, 2, 6)), FS)
    target = model.simulate(rng.standard_normal((k, 2)))
    mask = np.zeros(k, bool)
    mask[30:90] = True
    m = _plain_newton(model, target, 1e-3, "drive", mask)
    u = rng.standard_normal((k, 2)) * 0.1
    y = model.simulate(u)
    e = (target - y) * mask[:, None]
    got = m.update(u, y, e)
    # Only the in-slice drive moves, and only it is penalized.
    cols = np.repeat(mask, 2)
    g = _dense(m.weighted.taps, k)[:, cols]
    v = (u / m.scale).ravel()
    rhs = g.T @ (e * m.weights).ravel() - m.lam * v[cols]
    v[cols] += np.linalg.solve(g.T @ g + m.lam * np.eye(cols.sum()), rhs)
    literal = v.reshape(k, 2) * m.scale
    np.testing.assert_allclose(got, literal, rtol=0, atol=1e-9 * np.abs(literal).max())


def test_a_solve_inside_time_slices_gets_most_of_its_step_in_a_few_iterations(setups):
    # Cut at the slices' edges, a preconditioner inverting the lines the model barely
    # transmits (the campaign's λ) is mostly edge: here 5 iterations predicted -1.7 dB where
    # 40 reach -30.1, and on a 20-minute 7-post road CG stopped at a null step.
    rig, model, target = setups["linear"]
    k = target.shape[0]
    mask = slice_mask([(5.0, 7.0), (15.0, 20.0)], k, FS)
    truth = dfid.replicate(rig, target, dfid.NewtonILC(model, refine=False), 3).drive
    start = np.where(mask[:, None], 0.5 * truth, truth)
    y = rig.run(start)
    predicted = {}
    for iterations in (5, 40):
        m = dfid.NewtonILC(model, refine=False, memory=0, cg_maxiter=iterations)
        m.start(target, FS, mask)
        m.update(start, y, (target - y) * mask[:, None])
        predicted[iterations] = m.history[-1]["predicted_db"]
    assert predicted[40] < -25
    assert predicted[5] < predicted[40] + 10


def _over_the_limits():
    """A 2 x 2 FIR model, a target it can reach, and amplitude limits the exact drive breaks
    on a few samples."""
    rng = np.random.default_rng(12)
    k = 120
    model = dfid.FirModel(rng.standard_normal((2, 2, 6)), FS)
    drive = rng.standard_normal((k, 2))
    peak = np.abs(drive).max(axis=0)
    limits = dfid.DriveLimits(min=list(-0.8 * peak), max=list(0.8 * peak))
    return model, model.simulate(drive), limits


def test_a_drive_over_the_limits_is_planned_within_them_by_the_literal_masked_solve(
    monkeypatch,
):
    from dfid.methods import planning

    monkeypatch.setattr(planning, "PLAN_PASSES", 1)
    model, target, limits = _over_the_limits()
    k = target.shape[0]
    free_step = _plain_newton(model, target, 1e-3, "step")
    proposal = free_step.update(np.zeros((k, 2)), np.zeros_like(target), target)
    assert limits.violations(proposal, FS)
    m = _plain_newton(model, target, 1e-3, "step")
    m.bound(limits)
    got = m.update(np.zeros((k, 2)), np.zeros_like(target), target)
    # Literal: clip, then (G_fᵀ G_f + λI) x = G_fᵀ G r over the samples the clip left free,
    # r what it removed, and the sum clipped again.
    clipped = limits.clip(proposal, FS)
    free = (clipped == proposal).ravel()
    g = _dense(m.weighted.taps, k)
    removed = ((proposal - clipped) / m.scale).ravel()
    gf = g[:, free]
    back = np.zeros(2 * k)
    back[free] = np.linalg.solve(gf.T @ gf + m.lam * np.eye(free.sum()), gf.T @ (g @ removed))
    literal = limits.clip(clipped + back.reshape(k, 2) * m.scale, FS)
    np.testing.assert_allclose(got, literal, rtol=0, atol=1e-9 * np.abs(literal).max())
    assert not limits.violations(got, FS)

    def predicted(u):  # the weighted error the model predicts after playing u
        return np.linalg.norm((target - model.simulate(u)) * m.weights)

    assert predicted(got) < 0.9 * predicted(clipped)
    for key, u in (("clip_db", clipped), ("limits_db", got)):
        assert m.history[-1][key] == pytest.approx(
            20 * np.log10(predicted(u) / predicted(proposal))
        )
    monkeypatch.undo()  # more passes plan no worse
    more = _plain_newton(model, target, 1e-3, "step")
    more.bound(limits)
    planned = more.update(np.zeros((k, 2)), np.zeros_like(target), target)
    assert not limits.violations(planned, FS)
    assert predicted(planned) <= predicted(got) * (1 + 1e-12)


@pytest.mark.filterwarnings("ignore:replicate. run 1's drive was clipped")
def test_planning_within_the_limits_beats_the_loops_clip():
    model, target, limits = _over_the_limits()
    rig = dfid.ModelRig(model, limits=limits)
    results = {
        plan: dfid.replicate(
            rig,
            target,
            dfid.NewtonILC(model, refine=False, plan_limits=plan),
            iterations=4,
            progress=False,
        )
        for plan in (True, False)
    }
    assert results[True].clipped == [] and results[False].clipped
    planned, clipped = (results[p].nee_db[results[p].accepted].max(axis=1).min() for p in results)
    assert planned < clipped - 1.0
