"""One test per figure type: it draws, and holds the artists a reader needs (lines, labels,
units, legends)."""

import numpy as np
import pytest

import dfid
from dfid import ident, inverse, plot

pytest.importorskip("matplotlib")

FS = 1000.0
RNG = np.random.default_rng(0)


def labels(ax):
    return ax.get_xlabel(), ax.get_ylabel()


def legend_texts(ax):
    legend = ax.get_legend()
    return [t.get_text() for t in legend.get_texts()] if legend else []


@pytest.fixture(scope="module")
def model():
    taps = RNG.standard_normal((2, 2, 64)) * np.exp(-np.arange(64) / 10)
    return dfid.FirModel(taps, FS)


def test_run_history_marks_rejected_runs():
    nee = np.array([[0.0, 0.0], [-10, -8], [-5, -4], [-20, -18]])
    fig = plot.run_history(nee, [True, True, False, True], names=["fz", "ax"])
    ax = fig.axes[0]
    assert labels(ax) == ("rig run", "NEE (dB)")
    texts = legend_texts(ax)
    assert "fz" in texts and "fz: rejected" in texts
    rejected = [line for line in ax.get_lines() if line.get_marker() == "x"]
    assert len(rejected) == 2 and list(rejected[0].get_xdata()) == [2]


def test_max_error_has_a_log_panel_per_channel():
    fig = plot.max_error(
        np.abs(RNG.standard_normal((5, 3))), names=["a", "b", "c"], units=["m", "N", "V"]
    )
    assert len(fig.axes) == 3
    assert all(ax.get_yscale() == "log" for ax in fig.axes)
    assert fig.axes[1].get_ylabel() == "max |error| (N)"
    assert fig.axes[-1].get_xlabel() == "rig run"


def test_channels_grid_shows_target_response_and_error():
    d = RNG.standard_normal((500, 3))
    fig = plot.channels(FS, d, 0.9 * d, names=["x", "y", "z"], units=["m"] * 3)
    assert len(fig.axes) == 6
    assert legend_texts(fig.axes[0]) == ["target", "response"]
    assert legend_texts(fig.axes[1]) == ["error"]
    assert fig.axes[2].get_ylabel() == "y (m)"
    assert np.allclose(fig.axes[1].get_lines()[0].get_ydata(), 0.1 * d[:, 0])


def test_psd_overlays_and_the_drive():
    d = RNG.standard_normal((4000, 2))
    u = RNG.standard_normal((4000, 1))
    fig = plot.psd(
        FS,
        d,
        0.5 * d,
        u,
        names=["a", "b"],
        units=["m", "m"],
        drive_names=["F"],
        drive_units=["N"],
        band=(1.0, 300.0),
    )
    assert len(fig.axes) == 3
    assert legend_texts(fig.axes[0]) == ["target", "response", "error"]
    assert legend_texts(fig.axes[2]) == ["F"]
    assert (
        fig.axes[2].get_ylabel() == "PSD (N²/Hz)"
        and fig.axes[2].get_title(loc="right") == "drive (N)"
    )
    assert fig.axes[1].get_title(loc="right") == "b"
    assert fig.axes[0].get_xlim() == (1.0, 300.0)
    target, response, _ = (line.get_ydata() for line in fig.axes[0].get_lines())
    assert np.allclose(response, 0.25 * target)


def test_psd_gives_each_drive_unit_its_panel_and_low_content_a_log_axis():
    import scipy.signal

    sos = scipy.signal.butter(4, 10.0, fs=FS, output="sos")
    d = scipy.signal.sosfilt(sos, RNG.standard_normal((20000, 1)), axis=0)
    u = RNG.standard_normal((20000, 3))
    fig = plot.psd(
        FS, d, d, u, units=["m"], drive_names=["F", "x", "G"], drive_units=["N", "m", "N"]
    )
    assert len(fig.axes) == 3
    assert fig.axes[1].get_ylabel() == "PSD (N²/Hz)" and legend_texts(fig.axes[1]) == ["F", "G"]
    assert fig.axes[2].get_ylabel() == "PSD (m²/Hz)" and legend_texts(fig.axes[2]) == ["x"]
    assert all(ax.get_xscale() == "log" for ax in fig.axes)
    f = fig.axes[0].get_lines()[0].get_xdata()
    assert f[1] <= 0.5  # lines fine enough for content below 10 Hz
    wide = plot.psd(FS, u[:, :1], u[:, :1])
    assert wide.axes[0].get_xscale() == "linear"


def test_frf_with_coherence(model):
    u = RNG.standard_normal((8000, 2))
    frf = ident.h1(u, model.simulate(u), FS, nperseg=256)
    fig = plot.frf(
        {"model": model},
        frf,
        output_names=["y0", "y1"],
        input_names=["u0", "u1"],
        output_units=["m", "m"],
        input_units=["N", "N"],
    )
    assert len(fig.axes) == 3 * 2 * 2
    titles = [ax.get_title(loc="right") for ax in fig.axes]
    assert "y1 / u0" in titles
    assert any(ax.get_ylabel() == "coherence" for ax in fig.axes)
    assert any(ax.get_ylabel() == "|H| (m/N)" for ax in fig.axes)
    # The phase is unwrapped: no jump of a half turn between neighbouring points.
    phase = fig.axes[1].get_lines()[0].get_ydata()
    assert np.nanmax(np.abs(np.diff(phase))) < 180


def test_frf_fades_h1_and_hides_the_phase_where_coherence_is_low():
    taps = np.zeros((1, 1, 32))
    taps[0, 0, 3] = 1.0
    model = dfid.FirModel(taps, FS)
    # The drive has no content above 100 Hz: there the coherence falls to about 0.
    drive = scipy_lowpass(RNG.standard_normal((16000, 1)))
    noise = 0.01 * RNG.standard_normal((16000, 1))
    frf = ident.h1(drive, model.simulate(drive) + noise, FS, nperseg=512)
    fig = plot.frf({"model": model}, frf, coherence_min=0.75)
    mag, ph, coh = fig.axes
    faded, solid = (line for line in mag.get_lines() if line.get_label() != "model")
    assert faded.get_alpha() < 0.5 and solid.get_label() == "H1 (coherent)"
    f = solid.get_xdata()
    assert (
        np.isnan(solid.get_ydata()[f > 200]).all() and np.isfinite(solid.get_ydata()[f < 50]).all()
    )
    model_phase = ph.get_lines()[0]
    hidden = model_phase.get_xdata() > 200
    assert np.isnan(model_phase.get_ydata()[hidden]).all()


def scipy_lowpass(u):
    import scipy.signal

    return scipy.signal.sosfilt(scipy.signal.butter(8, 100.0, fs=FS, output="sos"), u, axis=0)


def test_impulse_response_and_cascade(model):
    fig = plot.impulse_response(
        {"model": model},
        output_names=["a", "b"],
        input_names=["F", "G"],
        output_units=["m", "m"],
        input_units=["N", "V"],
    )
    assert len(fig.axes) == 4 and labels(fig.axes[1]) == ("time (s)", "impulse response (m/V)")
    assert [ax.get_title(loc="right") for ax in fig.axes] == ["a / F", "a / G", "b / F", "b / G"]
    assert legend_texts(fig.axes[0]) == ["model", "end of window"]
    inv = inverse.lstsq_inverse(model, 256, 64)
    values = inverse.cascade(model, inv)
    fig = plot.cascade(values, FS, delay=64)
    assert len(fig.axes) == 4
    diag = fig.axes[0].get_lines()[0].get_ydata()
    assert np.argmax(diag) == 64  # a delayed identity peaks at Δ on the diagonal
    assert "Δ" in legend_texts(fig.axes[0])


def test_nee_history_and_time_histories():
    fig = plot.nee_history({"LMS": [-10, -20, -30]}, title="passes")
    assert legend_texts(fig.axes[0]) == ["LMS"] and fig.get_suptitle() == "passes"
    ticks = fig.axes[0].get_xticks()
    assert np.allclose(ticks, np.round(ticks))  # whole runs only
    d = RNG.standard_normal(300)
    fig = plot.time_histories(FS, d, {"run 3": 0.5 * d}, unit="m")
    assert len(fig.axes) == 2 and fig.axes[0].get_ylabel() == "response (m)"


def test_comparison_gives_each_method_its_own_error_panel():
    d = np.sin(np.linspace(0, 20, 500))
    runs = {
        "Newton ILC": ([0.0, -30.0, -60.0], 0.999 * d),
        "PT-Fx-LMS": ([0.0, -5, -9, -12], 0.9 * d),
    }
    fig = plot.comparison(FS, d, runs, unit="m", title="both")
    top, newton, pt = fig.axes
    assert legend_texts(top) == ["Newton ILC", "PT-Fx-LMS"] and fig.get_suptitle() == "both"
    assert newton.get_title(loc="right") == "Newton ILC, run 2: NEE -60.0 dB"
    assert np.allclose(pt.get_lines()[0].get_ydata(), 0.1 * d)
    assert newton.get_ylim() == pt.get_ylim()  # one scale: the smaller error looks smaller


def test_error_events_marks_the_worst_seconds_as_one_event_where_they_touch():
    e = 0.01 * RNG.standard_normal(10_000)  # 10 s at 1 kHz
    e[2000:4000] *= 50  # seconds 2 and 3: one event
    e[7000:8000] *= 20  # second 7
    fig = plot.error_events(FS, e, name="x", unit="m", events=3)
    ax = fig.axes[0]
    spans = sorted(p.get_x() for p in ax.patches)
    assert np.allclose(spans, [2.0, 7.0])  # seconds 2-3 merged, second 7 alone
    texts = [t.get_text() for t in ax.texts]
    assert len(texts) == 2 and all(t.startswith("RMS ") for t in texts)
    assert labels(ax) == ("time (s)", "error x (m)")


def test_drive_limits_draws_the_limits_and_marks_the_samples_at_one():
    u = np.column_stack([np.linspace(-1, 1, 1000), np.zeros(1000)])
    u[500:520, 0] = 0.5  # at the max of channel 0
    limits = dfid.DriveLimits(min=[-2.0, -1.0], max=[0.5, 1.0])
    fig = plot.drive_limits(FS, u, limits, names=["a", "b"], units=["N", "m"])
    first, second = fig.axes
    marked = [line for line in first.lines if line.get_label() == "at a limit"]
    assert len(marked) == 1 and np.allclose(marked[0].get_ydata(), 0.5)
    assert len(marked[0].get_xdata()) >= 20
    assert not [line for line in second.lines if line.get_label() == "at a limit"]
    assert first.get_ylabel() == "a (N)" and "at a limit" in legend_texts(first)


def test_a_long_record_is_drawn_as_its_envelope_with_every_peak():
    from dfid.plot.base import LINE_POINTS, _marks, _thinned

    rng = np.random.default_rng(5)
    x = rng.standard_normal(1_234_567)
    t, y = _thinned(1000.0, x)
    assert y.size <= LINE_POINTS and np.all(np.diff(t) >= 0)
    assert y.max() == x.max() and y.min() == x.min()  # the peaks stay
    np.testing.assert_array_equal(y, x[np.round(t * 1000.0).astype(int)])  # samples, in order
    # Each stretch's extremes: a spike anywhere shows.
    x[777_777] = 50.0
    assert 50.0 in _thinned(1000.0, x)[1]
    short = rng.standard_normal(300)
    t, y = _thinned(100.0, short)
    np.testing.assert_array_equal(y, short) and np.testing.assert_allclose(t, np.arange(300) / 100)
    at = np.zeros(100_000, bool)
    at[::3] = True
    k = _marks(at)
    assert k.size <= LINE_POINTS + 1 and at[k].all() and k[0] == 0


def test_a_large_rig_shows_each_outputs_dominant_path_only():
    from dfid.plot.models import ALL_PATHS, dominant_paths

    rng = np.random.default_rng(2)
    taps = 0.01 * rng.standard_normal((6, 4, 64))
    for i, j in enumerate([3, 0, 2, 1, 3, 0]):
        taps[i, j] *= 40  # each output's strongest input
    model = dfid.FirModel(taps, 1000.0)
    assert 6 * 4 > ALL_PATHS and dominant_paths(model) == [
        (0, 3),
        (1, 0),
        (2, 2),
        (3, 1),
        (4, 3),
        (5, 0),
    ]
    fig = plot.impulse_response({"m": model})
    drawn = [ax for ax in fig.axes if ax.axison]
    assert len(drawn) == 6 and "dominant path: 6 of the model's 24" in fig._suptitle.get_text()
    assert sorted(ax.get_title(loc="right") for ax in drawn)[0] == "y0 / u3"
    fig = plot.frf({"m": model})
    assert len([ax for ax in fig.axes if ax.axison]) == 2 * 6  # magnitude and phase per path
    small = dfid.FirModel(taps[:2, :2], 1000.0)
    assert dominant_paths(small) == [(0, 0), (0, 1), (1, 0), (1, 1)]
    assert len(plot.impulse_response({"m": small}).axes) == 4
