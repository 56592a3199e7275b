"""The acceptance metrics of MIL-STD-810H TWR practice: TRAC, the shock response spectrum and
the global RMS, ASD and SRS errors, against their formulas, scipy and analytic cases."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import signal as sps
from scipy.integrate import solve_ivp

from dfid import ParameterError, ShapeError, metrics

FS = 51_200.0
TAU, PEAK = 0.011, 100.0  # the 11 ms, 100 g half-sine of shock testing


def half_sine(seconds: float = 0.2) -> np.ndarray:
    t = np.arange(int(seconds * FS)) / FS
    return np.where(t < TAU, PEAK * np.sin(np.pi * t / TAU), 0.0)[:, None]


def test_trac_is_its_formula():
    rng = np.random.default_rng(0)
    d = rng.standard_normal((5000, 3))
    y = 0.7 * d + 0.3 * rng.standard_normal((5000, 3))
    want = [
        np.dot(d[:, c], y[:, c]) ** 2 / (d[:, c] @ d[:, c] * (y[:, c] @ y[:, c])) for c in range(3)
    ]
    np.testing.assert_allclose(metrics.trac(y, d), want, rtol=1e-12)
    assert metrics.trac(3.0 * d, d) == pytest.approx([1.0] * 3, abs=1e-12)  # shape, not level
    framed = metrics.trac(y, d, fs=1000.0, frame=1.0, overlap=0.5)
    assert framed.shape == (9, 3)
    np.testing.assert_allclose(framed[1], metrics.trac(y[500:1500], d[500:1500]), rtol=1e-9)


def test_a_sines_trac_against_its_shifted_copy_is_cos_squared():
    t = np.arange(10_000) / 1000.0
    d = np.sin(2 * np.pi * 10 * t)[:, None]
    for phase in (0.3, 1.0, np.pi / 2):
        y = np.sin(2 * np.pi * 10 * t - phase)[:, None]
        assert metrics.trac(y, d)[0] == pytest.approx(np.cos(phase) ** 2, abs=1e-9)
    assert metrics.trac(np.zeros_like(d), d)[0] == 0.0  # a silent response: no shape
    assert np.isnan(metrics.trac(d, np.zeros_like(d))[0])  # a silent target: none to match
    with pytest.raises(ParameterError, match="fs"):
        metrics.trac(d, d, frame=1.0)
    with pytest.raises(ShapeError):
        metrics.trac(d[:10], d)


def absolute_acceleration(f_n: float, q: float) -> sps.lti:
    """Base acceleration in, the mass's absolute acceleration out."""
    w, z = 2 * np.pi * f_n, 0.5 / q
    return sps.lti([2 * z * w, w**2], [1.0, 2 * z * w, w**2])


def test_srs_equals_the_exact_oscillator_for_a_ramp_interpolated_input():
    # Smallwood's recursion is exact for an input linear between samples: scipy's lsim with
    # linear interpolation integrates the same continuous system exactly.
    x = half_sine(0.1)
    padded = np.vstack([x, np.zeros((int(FS / 10), 1))])  # room for the residual at 10 Hz
    t = np.arange(padded.shape[0]) / FS
    for f_n in (10.0, 150.0, 2000.0):
        _, a, _ = sps.lsim(absolute_acceleration(f_n, 10.0), padded[:, 0], t, interp=True)
        primary, residual = a[: x.shape[0]], a[x.shape[0] : x.shape[0] + int(FS / f_n) + 2]
        for kind, want in (
            ("primary", np.abs(primary).max()),
            ("residual", np.abs(residual).max()),
            ("maximax", np.abs(a[: x.shape[0] + int(FS / f_n) + 2]).max()),
            ("positive", max(primary.max(), residual.max())),
        ):
            got = metrics.srs(x, FS, [f_n], kind=kind)[0, 0]
            assert got == pytest.approx(want, rel=1e-7), (f_n, kind)


def test_half_sine_srs_within_1_percent_of_the_continuous_pulse_from_10_hz_to_3_khz():
    # The reference: the oscillator driven by the continuous half-sine, integrated by
    # DOP853 and sampled 16 times finer than the record.
    freqs = np.geomspace(10.0, 3000.0, 9)
    got = metrics.srs(half_sine(), FS, freqs)[:, 0]

    def base(t: float) -> float:
        return PEAK * np.sin(np.pi * t / TAU) if t < TAU else 0.0

    for f_n, value in zip(freqs, got, strict=True):
        w, z = 2 * np.pi * f_n, 0.05

        def rhs(t, s, w=w, z=z):
            return [s[1], -2 * z * w * s[1] - w**2 * s[0] - base(t)]

        end = TAU + 1.5 / f_n
        t = np.linspace(0.0, end, int(16 * FS * end))
        sol = solve_ivp(
            rhs,
            (0.0, end),
            [0.0, 0.0],
            t_eval=t,
            method="DOP853",
            rtol=1e-10,
            atol=1e-12,
            max_step=TAU / 50,
        )
        absolute = -2 * z * w * sol.y[1] - w**2 * sol.y[0]
        assert value == pytest.approx(np.abs(absolute).max(), rel=0.01), f_n


def test_srs_limits_and_arguments():
    x = half_sine()
    hi = metrics.srs(x, FS, [5000.0])[0, 0]
    assert hi == pytest.approx(PEAK, rel=0.02)  # a stiff oscillator rides the pulse
    with pytest.raises(ParameterError, match="kind"):
        metrics.srs(x, FS, [100.0], kind="peak")
    with pytest.raises(ParameterError, match="fs/2"):
        metrics.srs(x, FS, [30_000.0])
    with pytest.raises(ParameterError, match="q"):
        metrics.srs(x, FS, [100.0], q=0.2)
    freqs = metrics.default_srs_freqs(1000.0)
    assert freqs[0] == pytest.approx(2.0) and freqs[-1] <= 100.0


def test_global_rms_error_weights_channels_by_the_targets_mean_square():
    rng = np.random.default_rng(2)
    d = rng.standard_normal((4000, 2)) * [1.0, 3.0]
    y = d * [2.0, 1.0]  # +6.02 dB on the quiet channel only
    g = metrics.global_rms_error(y, d, 1000.0, frame=0.5, overlap=0.0)
    assert g.at == pytest.approx(np.arange(8) * 0.5 + 0.25)
    frames = d.reshape(8, 500, 2)
    ms = np.mean(frames**2, axis=1)
    want = ms[:, 0] / ms.sum(axis=1) * 20 * np.log10(2.0)
    np.testing.assert_allclose(g.db, want, rtol=1e-12)
    assert g.worst == pytest.approx(np.max(want))
    assert g.worst < 1.0  # about 0.6 dB: the loud channel dominates


def test_global_asd_and_srs_errors():
    rng = np.random.default_rng(3)
    d = rng.standard_normal((8000, 2)) * [1.0, 3.0]
    g = metrics.global_asd_error(2 * d, d, 1000.0, band=(10.0, 400.0))
    assert np.all((g.at >= 10) & (g.at <= 400))
    np.testing.assert_allclose(g.db, 10 * np.log10(4.0), rtol=1e-9)  # every channel +6 dB
    # The weights from scipy's Welch PSD of the target, not the implementation's own.
    f, sdd = sps.welch(d, 1000.0, nperseg=metrics.default_nperseg(1000.0), axis=0)
    keep = (f >= 10) & (f <= 400)
    w = sdd[keep, 0] ** 2 / np.sum(sdd[keep] ** 2, axis=1)
    g = metrics.global_asd_error(d * [2.0, 1.0], d, 1000.0, band=(10.0, 400.0))
    np.testing.assert_allclose(g.db, w * 10 * np.log10(4.0), rtol=1e-9)
    s = metrics.global_srs_error(0.5 * d, d, 1000.0)
    np.testing.assert_allclose(s.db, 20 * np.log10(0.5), rtol=1e-9)
    assert s.worst == pytest.approx(6.0206, abs=1e-3)


def test_the_acceptance_metrics_are_stop_criteria():
    rng = np.random.default_rng(5)
    d = rng.standard_normal((6000, 2))
    close, far = 1.02 * d, d + 0.5 * rng.standard_normal(d.shape)
    crit = metrics.Criterion(trac=0.99, global_rms_db=0.5, global_asd_db=1.0, global_srs_db=1.0)
    assert crit.met(close, d, 1000.0)
    assert not crit.met(far, d, 1000.0)
    assert not metrics.Criterion(global_rms_db=0.1).met(1.05 * d, d, 1000.0)  # 0.42 dB
    assert "trac 0.99" in str(crit) and "global_srs_db 1" in str(crit)
    scored = metrics.TargetMetrics(d, 1000.0)
    got = scored.acceptance(1.05 * d)
    assert got["global_rms_db"] == pytest.approx(20 * np.log10(1.05), rel=1e-9)
    assert got["global_asd_db"] == pytest.approx(20 * np.log10(1.05), rel=1e-9)
    assert got["global_srs_db"] == pytest.approx(20 * np.log10(1.05), rel=1e-9)
    np.testing.assert_allclose(scored.summary(far)["trac"], metrics.trac(far, d), rtol=1e-12)


def test_score_is_summary_and_acceptance_with_one_psd():
    rng = np.random.default_rng(6)
    d = rng.standard_normal((5000, 2))
    y = d + 0.1 * rng.standard_normal(d.shape)
    scored = metrics.TargetMetrics(d, 1000.0)
    summary, acceptance = scored.score(y)
    assert acceptance == scored.acceptance(y)
    for key, value in scored.summary(y).items():
        np.testing.assert_array_equal(summary[key], value)


@pytest.mark.parametrize(
    ("k", "frame", "overlap"),
    [(12_007, 1.0, 0.5), (5000, 0.25, 0.3), (999, 2.0, 0.5), (1001, 0.1, 0.5)],
)
def test_framed_sums_equal_the_direct_sums(k, frame, overlap):
    # Hop sums for 50 % overlap, a cumulative sum otherwise: both must be the plain sums.
    x = np.random.default_rng(k).standard_normal((k, 3))
    starts, n = metrics.errors._frames(k, 1000.0, frame, overlap)
    direct = np.array([x[s : s + n].sum(axis=0) for s in starts])
    np.testing.assert_allclose(
        metrics.errors._framed_sums(x, starts, n), direct, rtol=1e-10, atol=1e-10
    )


def test_frames_at_rest_do_not_decide_the_global_rms_error():
    """The demo's -89 dB NEE replication reported 3.68 dB: its worst frame was the last,
    where the target's RMS is 0.008 % of its overall RMS. Frames holding the last 0.1 % of
    the target's squared level are left out."""
    fs = 1000.0
    t = np.arange(20_000) / fs
    d = (np.sin(2 * np.pi * 3 * t) * np.where(t < 18.0, 1.0, 1e-4))[:, None]
    y = d + 1e-4 * np.sin(2 * np.pi * 50 * t)[:, None]  # right where it moves, noise at rest
    g = metrics.global_rms_error(y, d, fs)
    assert np.abs(g.db).max() > 3  # a frame at rest, a ratio of two noise levels
    assert not g.held[-1] and g.held[: int(0.8 * g.held.size)].all()
    assert g.worst < 0.01
    assert metrics.Criterion(global_rms_db=1.0).met(y, d, fs)
    assert g.span is not None and g.span[1] < 18.5


def test_the_span_each_global_error_is_judged_over_is_where_the_target_is():
    """A 20-40 Hz burst from 5 s to 10 s of a 30 s record: its frames and lines are judged,
    the rest are not, and TargetMetrics.judged says so (a report states it)."""
    import scipy.signal

    fs = 1000.0
    rng = np.random.default_rng(3)
    sos = scipy.signal.butter(6, [20.0, 40.0], "bandpass", fs=fs, output="sos")
    burst = scipy.signal.sosfiltfilt(sos, rng.standard_normal(5000))
    d = np.zeros((30_000, 1))
    d[5000:10_000, 0] = burst * np.hanning(5000)
    d += 1e-5 * rng.standard_normal(d.shape)
    judged = metrics.TargetMetrics(d, fs).judged()
    t0, t1 = judged["global_rms_db"]
    assert 4.0 <= t0 and t1 <= 11.0
    f0, f1 = judged["global_asd_db"]  # Welch lines 7.8 Hz apart, Hann leakage: 0-47 Hz
    assert f0 <= 20.0 and 40.0 <= f1 <= 60.0
    f0, f1 = judged["global_srs_db"]  # an SRS responds far above: its peak acceleration
    assert f0 <= 20.0 and 40.0 <= f1 <= 200.0
    assert metrics.TargetMetrics(np.zeros((5000, 1)), fs).judged()["global_rms_db"] is None


def test_held_is_the_fewest_loudest_entries_holding_the_share():
    g = metrics.GlobalError(
        np.arange(5.0),
        np.array([1.0, 9.0, 2.0, 0.5, 3.0]),
        np.array([0.5, 0.0004, 0.3, 0.1996, 0.0]),
    )
    np.testing.assert_array_equal(g.held, [True, False, True, True, False])
    assert g.worst == 2.0
    assert metrics.GlobalError(np.arange(2.0), np.array([1.0, -4.0])).worst == 4.0
