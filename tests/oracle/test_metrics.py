from __future__ import annotations

import numpy as np
import pytest

from dfid import ShapeError, metrics


def test_nee_is_eq_2_51_per_channel():
    d = np.array([[1.0, 2.0], [-1.0, 0.0], [3.0, 2.0]])
    e = np.array([[0.1, 0.0], [0.0, 0.2], [0.0, 0.0]])
    np.testing.assert_allclose(metrics.nee(e, d), [0.01 / 11, 0.04 / 8])
    np.testing.assert_allclose(metrics.nee_db(e, d), 10 * np.log10([0.01 / 11, 0.04 / 8]))
    np.testing.assert_array_equal(metrics.max_abs_error(e), [0.1, 0.2])


def test_zero_target_and_shape_checks():
    assert metrics.nee([0.0, 0.0], [0.0, 0.0])[0] == 0.0
    assert metrics.nee([1.0, 0.0], [0.0, 0.0])[0] == np.inf
    assert metrics.nee_db([0.0], [1.0])[0] == -np.inf
    with pytest.raises(ShapeError):
        metrics.nee(np.zeros((3, 2)), np.ones((3, 1)))
    with pytest.raises(ShapeError):
        metrics.nee(np.zeros(3), np.ones(4))


# --- durability metrics ---------------------------------------------------------------------


def test_rainflow_matches_astm_e1049_example():
    # The standard's worked example (its Fig. 6 history and the table of counts beside it).
    from dfid.metrics import rainflow

    r, n = rainflow(np.array([-2, 1, -3, 5, -1, 3, -4, 4, -2], float))
    table = {}
    for rr, nn in zip(r, n, strict=True):
        table[rr] = table.get(rr, 0) + nn
    assert table == {3.0: 0.5, 4.0: 1.5, 6.0: 0.5, 8.0: 1.0, 9.0: 0.5}


def test_rainflow_agrees_with_the_rainflow_package():
    rf = pytest.importorskip("rainflow")
    from dfid.metrics import pseudo_damage, rainflow

    x = np.random.default_rng(0).standard_normal(20_000).cumsum()
    r, n = rainflow(x)
    ref = rf.count_cycles(x)
    assert n.sum() == pytest.approx(sum(c for _, c in ref))
    for m in (3.0, 5.0, 8.0):
        expected = sum(c * rr**m for rr, c in ref)
        assert pseudo_damage(x[:, None], m)[0] == pytest.approx(expected, rel=1e-12)


def test_damage_in_time_puts_each_cycle_at_its_reversals_as_the_rainflow_package_does():
    rf = pytest.importorskip("rainflow")
    from dfid.metrics import damage_in_time, pseudo_damage

    rng = np.random.default_rng(4)
    x = np.column_stack([rng.standard_normal(30_000).cumsum(), rng.standard_normal(30_000)])
    exponents, window = (3.0, 5.5, 8.0), 700
    got = damage_in_time(x, window, exponents)
    assert got.shape == (-(-30_000 // window), 2, 3)
    for c in range(2):
        want = np.zeros((got.shape[0], 3))
        for rng_, _, count, start, end in rf.extract_cycles(x[:, c]):
            for k, m in enumerate(exponents):
                want[start // window, k] += 0.5 * count * rng_**m
                want[end // window, k] += 0.5 * count * rng_**m
        np.testing.assert_allclose(got[:, c], want, rtol=1e-9, atol=0)
        for k, m in enumerate(exponents):  # the windows add up to the record's damage
            assert got[:, c, k].sum() == pytest.approx(pseudo_damage(x[:, [c]], m)[0], rel=1e-12)


def test_repeated_damage_is_what_each_pass_of_a_long_repetition_adds():
    """N passes in a row, counted by the rainflow package, against N times the repeated
    damage: equal but for the first pass (its largest cycles are half cycles there), so
    the difference per pass falls as 1/N and is within one pass's largest cycle."""
    rf = pytest.importorskip("rainflow")
    from dfid.metrics import pseudo_damage, repeated_damage

    rng = np.random.default_rng(8)
    x = np.column_stack([rng.standard_normal(3_000).cumsum(), rng.standard_normal(3_000)])
    exponents = (3.0, 5.0, 8.0)
    per_pass = repeated_damage(x, exponents)
    assert per_pass.shape == (2, 3)
    assert np.all(per_pass > 0)
    for c in range(2):
        largest = np.ptp(x[:, c])
        for k, m in enumerate(exponents):
            once = pseudo_damage(x[:, [c]], m)[0]
            assert once < per_pass[c, k]  # the closed largest cycle adds to one pass
            gaps = []
            for n in (5, 40):
                counted = sum(cnt * r**m for r, cnt in rf.count_cycles(np.tile(x[:, c], n)))
                gaps.append(abs(counted / n - per_pass[c, k]))
                assert gaps[-1] <= largest**m / n
            assert gaps[1] < gaps[0] / 4  # as 1/N


def test_rainflow_takes_one_channel_only():
    from dfid.metrics import rainflow

    with pytest.raises(ShapeError, match="channel"):
        rainflow(np.zeros((10, 2)))


def test_target_metrics_once_equal_the_summary():
    rng = np.random.default_rng(3)
    d = rng.standard_normal((8000, 3)).cumsum(axis=0)
    ref = metrics.TargetMetrics(d, 1000.0, band=(5.0, 200.0))
    for y in (0.9 * d, d + rng.standard_normal(d.shape)):
        got = ref.summary(y)
        want = {
            "nee_db": metrics.nee_db(d - y, d),
            "spectral_nee_db": metrics.spectral_nee_db(y, d, 1000.0, band=(5.0, 200.0)),
            "rms_ratio_db": metrics.rms_ratio_db(y, d),
            "asd_max_db": metrics.asd_error(y, d, 1000.0, band=(5.0, 200.0)).max_db,
            "pseudo_damage_ratio": metrics.pseudo_damage_ratio(y, d),
        }
        for key, value in want.items():
            np.testing.assert_allclose(got[key], value, rtol=1e-12, atol=1e-12, err_msg=key)
    crit = metrics.Criterion(nee_db=-10)
    assert crit.values(0.9 * d, d, 1000.0)["nee_db"] == pytest.approx(metrics.nee_db(0.1 * d, d))
    assert crit.values(d, 2 * d, 1000.0)["nee_db"] == pytest.approx(metrics.nee_db(d, 2 * d))


def test_pseudo_damage_ratio_scales_with_the_basquin_exponent():
    from dfid.metrics import pseudo_damage_ratio

    x = np.random.default_rng(1).standard_normal((5000, 2)).cumsum(axis=0)
    assert pseudo_damage_ratio(1.1 * x, x, 5.0) == pytest.approx([1.1**5] * 2, rel=1e-12)
    assert pseudo_damage_ratio(x, x, 3.0) == pytest.approx([1.0, 1.0])


def test_rms_and_asd_errors():
    from dfid.metrics import asd_error, rms_error, rms_ratio_db

    rng = np.random.default_rng(2)
    d = rng.standard_normal((20_000, 1))
    assert rms_ratio_db(2 * d, d) == pytest.approx([20 * np.log10(2)])
    assert rms_error(d - 0.9 * d) == pytest.approx(0.1 * np.sqrt(np.mean(d**2, axis=0)))
    a = asd_error(2 * d, d, 1000.0, band=(10.0, 400.0))
    assert a.freqs.min() >= 10 and a.freqs.max() <= 400
    assert np.allclose(a.ratio_db, 20 * np.log10(2))
    assert a.max_db == pytest.approx(a.min_db)


def test_stop_criterion_ends_a_replication():
    import dfid
    from dfid import benches, ident
    from dfid.metrics import Criterion

    rig = benches.linear()
    u = np.random.default_rng(0).standard_normal((4000, 1)) * 1000
    model = ident.lstsq(u, rig.run(u), 300, fs=rig.fs)
    target = rig.run(np.random.default_rng(1).standard_normal((4000, 1)) * 500)
    crit = Criterion(pseudo_damage=0.1, rms_ratio_db=0.5)
    r = dfid.replicate(rig, target, dfid.PTFxLMS(model), 200, stop=crit)
    assert r.status == 0 and "stop criterion" in r.message
    assert crit.met(r.response, target, rig.fs)
    assert r.runs < 200
    with pytest.raises(dfid.ParameterError, match="bound"):
        Criterion().met(target, target, rig.fs)


def test_the_callback_can_stop_the_loop():
    import dfid
    from dfid import benches, ident

    rig = benches.linear()
    u = np.random.default_rng(0).standard_normal((2000, 1)) * 1000
    model = ident.lstsq(u, rig.run(u), 200, fs=rig.fs)
    target = rig.run(np.random.default_rng(1).standard_normal((2000, 1)) * 500)
    r = dfid.replicate(rig, target, dfid.PTFxLMS(model), 50, callback=lambda run, info: run == 3)
    assert r.status == 3 and r.runs == 4


@pytest.mark.parametrize("nperseg", [128, 129, 1000])
def test_welch_equals_scipy(nperseg):
    from scipy import signal

    x = np.random.default_rng(5).standard_normal((20_000, 3)).cumsum(axis=0)
    f, p = metrics.welch(x, 500.0, nperseg)
    f_ref, p_ref = signal.welch(x, 500.0, nperseg=nperseg, axis=0)
    np.testing.assert_allclose(f, f_ref)
    np.testing.assert_allclose(p, p_ref, rtol=1e-10, atol=1e-14 * p_ref.max())


def test_welch_takes_any_layout_and_channel_count(monkeypatch):
    from scipy import signal

    x = np.random.default_rng(6).standard_normal((3000, 7))
    want = signal.welch(x, 100.0, nperseg=256, axis=0)[1]
    for view in (x, np.asfortranarray(x), x[:, ::2], x[:, 3:4]):
        ref = signal.welch(view, 100.0, nperseg=256, axis=0)[1]
        np.testing.assert_allclose(metrics.welch(view, 100.0, 256)[1], ref, rtol=1e-10)
    monkeypatch.setenv("DFID_THREADS", "1")  # one group of channels: the same spectra
    np.testing.assert_allclose(metrics.welch(x, 100.0, 256)[1], want, rtol=1e-10)
