from __future__ import annotations

import numpy as np
import pytest

import dfid
from dfid import FirModel, ParameterError, benches, ident, signals
from dfid.methods import online_pass
from dfid.methods.base import gradient_step
from dfid.methods.line_steps import FLOOR_RANGE, FLOOR_STEP, LINE_FLOOR, TRUST
from dfid.operator import ModelOperator

from conftest import FS, random_fir


@pytest.fixture(scope="module")
def mimo():
    rng = np.random.default_rng(0)
    model = FirModel(random_fir(rng, 3, 2, 40), FS)
    drive = rng.standard_normal((600, 2))
    error = rng.standard_normal((600, 3))
    mu = rng.uniform(0.01, 0.05, (3, 2))
    return model, drive, error, mu


@pytest.mark.parametrize("wrap", [False, True])
def test_literal_and_fft_passes_agree(mimo, wrap):
    model, drive, error, mu = mimo
    fast = dfid.PTFxLMS(model, mu, wrap=wrap)
    literal = dfid.PTFxLMS(model, mu, wrap=wrap, fast=False)
    target = np.zeros((drive.shape[0], 3))
    fast.start(target, FS)
    literal.start(target, FS)
    a, b = fast.pass_(drive, error), literal.pass_(drive, error)
    assert np.abs(a - b).max() <= 1e-9 * np.abs(b - drive).max()
    assert not np.allclose(a, drive)


def test_the_fft_pass_is_the_model_adjoint(mimo):
    model, drive, error, _ = mimo
    op = ModelOperator(model, drive.shape[0])
    # <G u, e> = <u, Gᵀ e>: the pass really is the transpose of the model run from rest.
    assert np.vdot(op.apply(drive), error) == pytest.approx(
        np.vdot(drive, op.adjoint(error)), rel=1e-10
    )
    np.testing.assert_allclose(op.apply(drive), model.simulate(drive), atol=1e-10)


def test_online_pass_equals_play_then_batch_pass():
    rig = benches.random_mimo(2, 2, 4, seed=1)
    rng = np.random.default_rng(1)
    drive = rng.standard_normal((800, 2))
    target = rig.run(rng.standard_normal((800, 2)))
    x = rng.standard_normal((5000, 2))
    model = ident.lstsq(x, rig.run(x), 30, fs=FS)
    mu = np.full((2, 2), 0.05)
    online, y = online_pass(rig.plant, model, drive, target, mu)
    played = rig.run(drive)
    np.testing.assert_array_equal(y, played)
    pt = dfid.PTFxLMS(model, mu, fast=False, output_weights=None, scale_inputs=False)
    pt.start(target, FS)
    batch = pt.pass_(drive, target - played)
    np.testing.assert_allclose(online, batch, rtol=1e-12, atol=1e-14)
    pt_fast = dfid.PTFxLMS(model, mu, output_weights=None, scale_inputs=False)
    pt_fast.start(target, FS)
    scale = np.abs(batch - drive).max()
    assert np.abs(pt_fast.pass_(drive, target - played) - batch).max() <= 1e-9 * scale


def test_default_step_is_half_the_stability_limit(mimo):
    model, drive, _, _ = mimo
    op = ModelOperator(model, drive.shape[0])
    # λmax(GᵀG) ≤ max over frequency of σmax(G(f))² (the Toeplitz symbol bound), and is close.
    grid = np.linspace(0, FS / 2, 4001)
    symbol = max(np.linalg.svd(h, compute_uv=False)[0] ** 2 for h in model.frf(grid))
    assert 0.9 * symbol < op.lambda_max() < 1.02 * symbol
    mu = gradient_step(op, None, 0.5, "svd", 50.0)
    np.testing.assert_allclose(mu, 1.0 / op.lambda_max())
    eq61 = gradient_step(op, None, 0.5, "eq6.1", 50.0)
    energy = (model.taps**2).sum(axis=2)
    np.testing.assert_allclose(eq61, 2 / (energy * 50.0))
    with pytest.raises(ParameterError, match="step rule"):
        gradient_step(op, None, 0.5, "thesis", 50.0)


def test_the_default_step_is_per_line_on_mimo_models_only(mimo):
    model = mimo[0]
    siso = FirModel(model.taps[:1, :1], FS)
    assert dfid.PTFxLMS(siso).rule == "svd"  # the thesis's kind of step
    assert dfid.PTFxLMS(model).rule == "gram"
    assert dfid.PTFxLMS(model, fast=False).rule == "svd"  # the literal loop's
    for rule in ("line", "gram"):
        with pytest.raises(ParameterError, match="per-line step 'line|gram' needs the FFT"):
            dfid.PTFxLMS(model, step=rule, fast=False)
    with pytest.raises(ParameterError, match="step must be"):
        dfid.PTFxLMS(model, step="per-line")


def test_the_per_line_step_is_the_svd_step_when_the_model_is_flat():
    # One tap: the same gain matrix on every line, so every line gets λmax's step.
    taps = np.zeros((3, 2, 8))
    taps[:, :, 1] = np.random.default_rng(2).standard_normal((3, 2))
    model = FirModel(taps, FS)
    rng = np.random.default_rng(3)
    drive, error = rng.standard_normal((5000, 2)), rng.standard_normal((5000, 3))
    steps = []
    for rule in ("line", "svd"):
        pt = dfid.PTFxLMS(model, step=rule, band="whole", output_weights=None)
        pt.start(np.ones((5000, 3)), FS)
        steps.append(pt.pass_(drive, error) - drive)
    # The svd step's λmax bound carries 1 % of margin; the line step's floor adds to σmax².
    ratio = 1.01 / (1 + 1.01 * LINE_FLOOR)
    np.testing.assert_allclose(steps[0], steps[1] * ratio, rtol=1e-9, atol=1e-12)


def test_the_per_line_step_keeps_the_whole_band_step_where_the_target_has_nothing():
    # A flat model (σmax = 1 on every line) and a 30 Hz sine target: the lines at 30 Hz get
    # the per-line step, those far from it the whole-band one.
    taps = np.zeros((2, 2, 64))
    taps[:, :, 1] = np.eye(2)
    model = FirModel(taps, FS)
    target = np.zeros((8000, 2))
    t = np.arange(8000) / FS
    target[:, 0] = np.sin(2 * np.pi * 30 * t)
    pt = dfid.PTFxLMS(model, step="line", band="whole", output_weights=None)
    pt.start(target, FS)
    spectrum = pt.per_line.operator.spectrum[:, 0, 0].real
    freqs = np.fft.rfftfreq(pt.per_line.size, 1 / FS)
    lam = pt.op.lambda_max()
    on = np.abs(freqs - 30) < 1
    np.testing.assert_allclose(spectrum[on], 1.0 / (1.0 + LINE_FLOOR * lam), rtol=1e-9)
    np.testing.assert_allclose(spectrum[freqs > 100], 1.0 / lam, rtol=1e-12)


@pytest.fixture(scope="module")
def six_by_six():
    """An identified 6 × 6 rig whose lines span a condition of about 160, and a target of
    its own response."""
    rig = benches.random_mimo(6, 6, 12, seed=4, fs=256.0)
    x = signals.white_pink_noise(60.0, rig.fs, f1=0.5, f2=100.0, channels=6, seed=1)
    model = ident.lstsq(x, rig.run(x), 256, fs=rig.fs)
    truth = signals.white_pink_noise(100.0, rig.fs, f1=0.5, f2=100.0, channels=6, seed=6)
    return rig, model, rig.run(truth)


def test_the_per_line_step_reaches_the_lines_the_largest_one_starved(six_by_six):
    rig, model, target = six_by_six
    worst = {}
    for rule in ("svd", "line", "gram"):
        r = dfid.replicate(rig, target, dfid.PTFxLMS(model, step=rule), iterations=31)
        assert r.accepted.all(), rule
        worst[rule] = r.nee_db[r.accepted][-1].max()
    assert worst["svd"] > -10 and worst["line"] < -25, worst
    assert worst["gram"] < worst["line"] - 10, worst  # within a line too


def test_the_gram_step_is_the_inverse_gram_matrix_of_each_line():
    # One tap: the same gain matrix G on every line, so the windowed circulant is the
    # constant matrix safety · 2 (GᵀG + floor λmax I)⁻¹ on the plain gradient Gᵀe.
    taps = np.zeros((3, 2, 8))
    g = np.random.default_rng(7).standard_normal((3, 2))
    taps[:, :, 1] = g
    model = FirModel(taps, FS)
    rng = np.random.default_rng(8)
    drive, error = rng.standard_normal((5000, 2)), rng.standard_normal((5000, 3))
    target = np.ones((5000, 3))
    gram = dfid.PTFxLMS(model, step="gram", band="whole", output_weights=None, scale_inputs=False)
    gram.start(target, FS)
    plain = dfid.PTFxLMS(model, 1.0, band="whole", output_weights=None, scale_inputs=False)
    plain.start(target, FS)
    gradient = plain.pass_(drive, error) - drive
    lam = gram.op.lambda_max()
    p = 0.5 * 2 * np.linalg.inv(g.T @ g + LINE_FLOOR * lam * np.eye(2))
    np.testing.assert_allclose(
        gram.pass_(drive, error) - drive, gradient @ p.T, rtol=1e-9, atol=1e-12
    )


def test_the_per_line_step_at_the_records_start_is_the_step_inside(six_by_six):
    # A drive impulse in the model's weakest direction, at the start and inside: one step
    # from the error it makes takes back about as much of it at either place. With the
    # gradient cut at the record's start, the step at the start came back 10⁴ times as
    # large (the inverse of a cut gradient is not the cut inverse).
    _, model, target = six_by_six
    pt = dfid.PTFxLMS(model, line_floor=1e-6, band="whole", output_weights=None)
    pt.start(target, 256.0)
    weak = np.linalg.svd(pt.op.model.taps.sum(axis=2))[2][-1]
    back = {}
    for where in (0, 8000):
        v = np.zeros_like(target)
        v[where] = weak
        step = pt.per_line(pt.op.apply(v))
        back[where] = (np.linalg.norm(step), step[where] @ weak)
        if where == 0:
            cut = pt.per_line.operator(pt.op.adjoint(pt.op.apply(v)))
            assert np.linalg.norm(cut) > 100
    assert back[0][0] < 1.2 and back[8000][0] < 1.2, back
    assert back[0][1] == pytest.approx(back[8000][1], abs=0.05)


def test_the_adaptive_floor_carries_a_6x6_where_the_fixed_one_starves(six_by_six):
    rig, model, target = six_by_six
    worst = {}
    for floor in ("adaptive", LINE_FLOOR):
        pt = dfid.PTFxLMS(model, line_floor=floor)
        r = dfid.replicate(rig, target, pt, iterations=11)
        assert r.accepted.all(), floor
        worst[floor] = r.nee_db[-1].max()
    assert worst["adaptive"] < -40 and worst[LINE_FLOOR] > -35, worst
    floors = [h["floor"] for h in pt.history]
    assert floors == [LINE_FLOOR] * len(floors)


def _steps(floor="adaptive"):
    taps = np.zeros((3, 2, 8))
    g = np.random.default_rng(7).standard_normal((3, 2))
    taps[:, :, 1] = g
    pt = dfid.PTFxLMS(
        FirModel(taps, FS), line_floor=floor, band="whole", output_weights=None, scale_inputs=False
    )
    pt.start(np.ones((3000, 3)), FS)
    return pt.per_line, g


def test_the_trust_region_moves_the_floor_by_how_well_the_model_predicted_the_run():
    lines, g = _steps()
    assert lines.floor == LINE_FLOOR
    lines.judge(achieved=0.8, predicted=1.0)  # borne out
    assert lines.floor == pytest.approx(LINE_FLOOR / FLOOR_STEP)
    lines.judge(achieved=0.5, predicted=1.0)  # between TRUST's bounds: stays
    assert lines.floor == pytest.approx(LINE_FLOOR / FLOOR_STEP)
    lines.judge(achieved=0.1, predicted=1.0)  # the model promised more than the run gave
    assert lines.floor == pytest.approx(LINE_FLOOR)
    for _ in range(20):
        lines.judge(achieved=1.0, predicted=1.0)
    assert lines.floor == FLOOR_RANGE[0]
    lines.judge(achieved=0.1, predicted=1.0)
    lines.rejected()  # the step at 10 FLOOR_RANGE[0] went too far
    assert lines.floor == pytest.approx(FLOOR_RANGE[0] * FLOOR_STEP**2)
    lines.judge(achieved=-1.0, predicted=0.0)  # nothing predicted: nothing learnt
    for _ in range(20):  # borne out again, but never back to the floor rejected
        lines.judge(achieved=1.0, predicted=1.0)
    assert lines.floor == pytest.approx(FLOOR_RANGE[0] * FLOOR_STEP**2)
    for _ in range(20):
        lines.rejected()
    assert lines.floor == FLOOR_RANGE[1]
    # The step follows the floor: one tap, so the same matrix on every line.
    lam = lines.lam
    want = 0.5 * 2 * np.linalg.inv(g.T @ g + FLOOR_RANGE[1] * lam * np.eye(2))
    np.testing.assert_allclose(lines.operator.spectrum[5], want, rtol=1e-9)
    assert TRUST[0] > TRUST[1]


def test_a_direction_no_line_transmits_takes_the_whole_band_step():
    # Two inputs, one output, one tap: ĜᴴĜ = gᵀg is of rank 1 on every line. Its null
    # direction takes the whole-band step safety · 2 / λmax, not 1 / floor (what the
    # windows leak into it from the neighbouring lines would be blown up).
    taps = np.zeros((1, 2, 8))
    g = np.array([[0.8, -0.6]])
    taps[:, :, 1] = g
    pt = dfid.PTFxLMS(
        FirModel(taps, FS), line_floor=1e-8, band="whole", output_weights=None, scale_inputs=False
    )
    pt.start(np.ones((3000, 1)), FS)
    lines = pt.per_line
    lam = lines.lam
    along, null = g[0] / np.linalg.norm(g), np.array([0.6, 0.8])
    step = lines.operator.spectrum[7].real
    assert along @ step @ along == pytest.approx(1.0 / (1.0 + 1e-8 * lam), rel=1e-9)
    assert null @ step @ null == pytest.approx(1.0 / lam, rel=1e-9)
    assert null @ step @ along == pytest.approx(0.0, abs=1e-12)


def test_a_fixed_floor_stays_where_it_is_put():
    lines, _ = _steps(1e-3)
    lines.judge(achieved=1.0, predicted=1.0)
    lines.rejected()
    assert lines.floor == 1e-3 and not lines.adaptive


@pytest.mark.parametrize("bad", ["measured", 0.0, -1e-3])
def test_a_line_floor_that_is_neither_adaptive_nor_positive_is_refused(bad):
    taps = np.zeros((2, 2, 8))
    taps[:, :, 1] = np.eye(2)
    with pytest.raises(ParameterError, match="line_floor"):
        dfid.PTFxLMS(FirModel(taps, FS), line_floor=bad)


@pytest.fixture(scope="module")
def bench_models(identification_drive):
    out = {}
    for name in ("linear", "piecewise_linear", "mild_cubic"):
        rig = getattr(benches, name)()
        out[name] = (
            rig,
            ident.lstsq(identification_drive, rig.run(identification_drive), 1000, fs=FS),
            benches.service_target(rig),
        )
    return out


@pytest.mark.slow
@pytest.mark.parametrize("name", ["linear", "piecewise_linear", "mild_cubic"])
def test_case_study_1_pt_fx_lms_reaches_minus_50_db_in_100_runs(bench_models, name):
    rig, model, target = bench_models[name]
    result = dfid.replicate(rig, target, dfid.PTFxLMS(model), iterations=101)
    assert result.nee_db[-1, 0] <= -50
    assert result.nee_db[1, 0] < result.nee_db[0, 0]


@pytest.mark.slow
def test_eb_reaches_minus_60_db_within_50_runs_on_the_linear_bench(bench_models):
    rig, model, target = bench_models["linear"]
    eb = dfid.replicate(rig, target, dfid.EBPTFxLMS(model, sims=20), iterations=51)
    assert eb.nee_db[-1, 0] <= -60
    assert all(h["sims"] == 20 for h in eb.history)


@pytest.mark.slow
def test_fast_eb_stops_early_and_loses_at_most_3_db(bench_models):
    rig, model, target = bench_models["mild_cubic"]
    full = dfid.replicate(rig, target, dfid.EBPTFxLMS(model, sims=40), iterations=21)
    fast = dfid.replicate(
        rig, target, dfid.EBPTFxLMS(model, sims=40, stop_ratio=0.3), iterations=21
    )
    used = sum(h["sims"] for h in fast.history)
    assert used < 0.8 * sum(h["sims"] for h in full.history)
    assert fast.nee_db[fast.accepted][-1, 0] <= full.nee_db[full.accepted][-1, 0] + 3.0
    assert fast.history[0]["sims"] == 40  # never in the first sequence
    assert all(len(h["delta_db"]) == h["sims"] for h in fast.history)


def test_fast_eb_stops_when_the_slope_has_decayed_whichever_its_sign():
    from dfid.methods.estimation import fast_eb_stops

    growing = [1.0, 2.0, 3.0, 3.5]  # slopes 3.0, 1.8, 0.7 dB per pass: below 0.3 x 3.0 at 4
    assert not fast_eb_stops(growing[:3], 0.3) and fast_eb_stops(growing, 0.3)
    shrinking = [1.0, 0.5, 1 / 3, 0.3]  # Δ falling (m_i < 0): slopes -3.0, -1.8, -0.5
    assert not fast_eb_stops(shrinking[:3], 0.3) and fast_eb_stops(shrinking, 0.3)
    steepening = [1.0, 0.9, 0.5]  # eq 5.9 read literally stops here, where nothing decayed
    assert not fast_eb_stops(steepening, 0.3)
    assert not fast_eb_stops([1.0, 1.0, 0.5], 0.3)  # no initial slope: no decay to measure


@pytest.mark.slow
def test_a_larger_fast_eb_ratio_stops_sooner(bench_models):
    # The case: with eq 5.9 read literally, c = 0.3 never stopped (1500 passes) and
    # c = 0.1 stopped at pass 4.
    rig, model, target = bench_models["mild_cubic"]
    used = {}
    for c in (0.5, 0.3, 0.1):
        method = dfid.EBPTFxLMS(model, sims=100, stop_ratio=c, safety=0.9)
        r = dfid.replicate(rig, target, method, iterations=16, relax=False)
        used[c] = sum(h["sims"] for h in r.history)
    assert used[0.5] <= used[0.3] <= used[0.1] < 400


def test_eb_shows_its_simulation_passes(bench_models, monkeypatch):
    import io
    import sys

    rig, model, target = bench_models["linear"]
    shown = io.StringIO()
    shown.isatty = lambda: True
    monkeypatch.setattr(sys, "stderr", shown)
    dfid.replicate(rig, target, dfid.EBPTFxLMS(model, sims=4, progress=True), 2)
    text = shown.getvalue()
    assert "simulation pass 4/4" in text and "NEE_s" in text.splitlines()[-1]


def test_the_target_band_edge():
    from dfid.methods.pulse_train import target_band_edge

    t = np.arange(20000) / FS
    tone = np.sin(2 * np.pi * 10 * t)[:, None]
    assert 10.0 <= target_band_edge(tone, FS) <= 14.0
    assert target_band_edge(np.random.default_rng(0).standard_normal((20000, 2)), FS) == FS / 2
    assert target_band_edge(np.zeros((1000, 1)), FS) == FS / 2


def test_the_band_confines_step_and_drive_and_none_is_the_whole_band_step(bench_models):
    rig, model, target = bench_models["mild_cubic"]
    whole = dfid.PTFxLMS(model, band=None)
    banded = dfid.PTFxLMS(model)
    for m in (whole, banded):
        m.start(target, FS)
    assert whole.edge is None and 10 < banded.edge < 30
    np.testing.assert_allclose(whole.mu, 0.5 * 2 / whole.op.lambda_max())
    assert banded.mu.max() > whole.mu.max()  # the gain above the band no longer sets it
    drive = np.zeros_like(target)
    for _ in range(3):
        drive = banded.pass_(drive, target - rig.run(drive))
    f, p = dfid.metrics.welch(drive, FS, 2048)
    assert p[f > 2 * banded.edge].max() < 1e-8 * p.max()


@pytest.mark.slow
def test_pt_finds_the_drive_through_40_db_of_noise(bench_models):
    # The case: the whole-band step reached -20.8 dB; the floor is -40 dB.
    clean = benches.mild_cubic()
    rig = clean.with_noise(40.0, seed=1000)
    drive = benches.spring_identification_drive(fs=FS)
    model = dfid.ident.lstsq(drive, rig.run(drive), 1000, fs=FS)
    target = benches.lap_target(clean, 0)
    r = dfid.replicate(rig, target, dfid.PTFxLMS(model), 101)
    assert dfid.metrics.nee_db(target - clean.run(r.drive), target)[0] < -45
