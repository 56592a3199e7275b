"""The chapter 7 workflow on the simulated room, and the structure the thesis found (7.3)."""

import numpy as np
import pytest

import dfid
from dfid import acoustic
from dfid.alignment import resample
from dfid.daq import AcousticRoom

SEED = 0
RUNS = 20


def room(config, layout="unshifted"):
    speakers, mics = acoustic.CONFIGURATIONS[config]
    return AcousticRoom(layout, speakers=speakers, mics=mics, seed=SEED)


@pytest.fixture(scope="module")
def identified():
    """Per (configuration, layout): the room and its path-by-path identification."""
    cache = {}

    def get(config, layout="unshifted"):
        if (config, layout) not in cache:
            rig = room(config, layout)
            cache[config, layout] = rig, acoustic.identify_paths(rig, seconds=20.0)
        return cache[config, layout]

    return get


def replicate(rig, model, target, runs=RUNS):
    return acoustic.model_in_the_loop(
        rig, model, target, dfid.PTFxLMS(model), runs, validate_every=runs
    )


@pytest.mark.slow
def test_identification_recovers_the_room_and_its_clock_drift():
    # Without clock drift the fit is limited by noise and distortion only. With drift the
    # delay grows along the sweep, so one chirp per speaker leaves the high (late)
    # frequencies with a phase error; two find the drift, and the fit is as without it.
    errors = {}
    for drift, repeats in ((0.0, 2), (5.0, 2), (5.0, 1)):
        rig = AcousticRoom(drift_ppm=drift, seed=SEED)
        pid = acoustic.identify_paths(rig, seconds=20.0, repeats=repeats)
        assert pid.model.taps.shape == (2, 2, 512)
        assert [b.start for b in pid.blocks] == [0, pid.blocks[0].stop]
        if repeats == 1:
            assert pid.drift == 0.0
        else:
            assert abs(pid.drift - rig.drift) < 1e-8, (pid.drift, rig.drift)
        f = np.linspace(100, 3500, 200)
        true = dfid.FirModel(rig.impulse_response(1024), rig.fs).frf(f)
        true = true * np.exp(-2j * np.pi * f * pid_latency(rig, pid))[:, None, None]
        rel = np.abs(pid.model.frf(f) - true) ** 2 / np.abs(true) ** 2
        errors[drift, repeats] = 10 * np.log10(rel.mean(axis=0)).max()
        band = (pid.frf.freqs > 100) & (pid.frf.freqs < 3500)
        assert pid.frf.coherence[band].min() > 0.9
        assert np.all(pid.nee_db < -30)
    assert abs(rig.drift) * 1e6 > 1.0  # a drift the single chirp cannot survive
    assert errors[0.0, 2] < -30 and errors[5.0, 2] < -30, errors
    assert errors[5.0, 1] > errors[0.0, 2] + 10, errors


def pid_latency(rig, pid):
    """The delay the identification saw, from its response on the drive's clock (the drift
    it found removed) against the true chain."""
    truth = rig.linear_response(pid.drive)
    steady = resample(pid.response, np.arange(pid.response.shape[0]) / (1.0 + pid.drift))
    return dfid.align(steady, truth, fs=rig.fs).seconds


def test_identification_arguments_are_checked():
    rig = room("SISO")
    with pytest.raises(dfid.ParameterError, match="method"):
        acoustic.identify_paths(rig, method="rls")
    with pytest.raises(dfid.ParameterError, match="gap"):
        acoustic.identify_paths(rig, seconds=1.0, gap=0.01)
    for repeats in (0, 1.5):
        with pytest.raises(dfid.ParameterError, match="repeats"):
            acoustic.identify_paths(rig, seconds=1.0, repeats=repeats)
    with pytest.raises(dfid.DriveLimitError):
        acoustic.identify_paths(rig, seconds=1.0, amplitude=4.0)


def test_ground_truths_and_targets():
    one, two = acoustic.ground_truth("speech", 1), acoustic.ground_truth("sine", 2)
    assert one.shape == (100_000, 1) and two.shape == (100_000, 2)
    assert np.abs(one).max() == pytest.approx(2.0, rel=0.01)
    assert one[0, 0] == 0 and two[-1, 1] == 0  # tapered: starts and ends at rest
    spec = np.abs(np.fft.rfft(two, axis=0))
    freqs = np.fft.rfftfreq(100_000, 1 / 12_000)
    assert freqs[spec.argmax(axis=0)] == pytest.approx([100.0, 440.0], abs=0.2)
    with pytest.raises(dfid.ParameterError, match="kind"):
        acoustic.ground_truth("noise", 1)
    target, drive = acoustic.record_target(room("SIMO"), "sine")
    assert target.shape == (100_000, 2) and drive.shape == (100_000, 1)


def test_unshifted_siso_sine_recovers_the_ground_truth(identified):
    rig, pid = identified("SISO")
    target, truth = acoustic.record_target(room("SISO"), "sine")
    res = replicate(rig, pid.model, target)
    assert res.reduction_db[0] > 30
    u = dfid.align(res.drives[-1], truth, fs=rig.fs).aligned
    assert dfid.metrics.nee_db(truth - u, truth)[0] < -30


@pytest.mark.slow
@pytest.mark.parametrize("config", ["SISO", "MIMO"])
def test_speech_gains_30_db_of_spectral_nee_unshifted(identified, config):
    rig, pid = identified(config)
    target, _ = acoustic.record_target(room(config), "speech")
    res = replicate(rig, pid.model, target, runs=30)
    assert np.all(res.reduction_db >= 30)
    # The first run plays silence: spectral NEE 0 dB; the measurement tracks the model's.
    assert res.spectral_nee_db[0] == pytest.approx(np.zeros(rig.n_outputs), abs=0.1)
    assert np.all(res.model_spectral_nee_db[-1] <= res.spectral_nee_db[-1] + 1.0)


@pytest.mark.slow
def test_miso_shares_the_energy_yet_matches_the_target(identified):
    rig, pid = identified("MISO")
    target, truth = acoustic.record_target(room("MISO"), "sine")
    res = replicate(rig, pid.model, target)
    assert res.reduction_db[0] > 30
    u = res.drives[-1]
    share = np.sum(u**2, axis=0) / np.sum(u**2)
    assert share.min() > 0.1  # both speakers carry the sound
    aligned = dfid.align(u, truth, fs=rig.fs).aligned
    assert dfid.metrics.nee_db(truth - aligned, truth).max() > -10  # not the ground truth
    # Each speaker's drive holds both tones, where the ground truth put one on each.
    spec = np.abs(np.fft.rfft(u, axis=0))
    lines = spec[[int(100 * 100_000 / 12_000), int(440 * 100_000 / 12_000)]]
    assert np.all(lines > 0.05 * lines.max())


@pytest.mark.slow
def test_a_shifted_layout_needs_re_identification(identified):
    rig, fresh = identified("SISO", "shifted")
    _, stale = identified("SISO")
    target, _ = acoustic.record_target(room("SISO"), "speech")
    new = replicate(rig, fresh.model, target)
    old = replicate(rig, stale.model, target)
    assert new.spectral_nee_db[-1, 0] < old.spectral_nee_db[-1, 0] - 15
    assert old.spectral_nee_db[-1, 0] > -15


@pytest.mark.slow
def test_measured_in_the_loop_aligns_every_acquisition(identified):
    rig, pid = identified("SISO")
    target, _ = acoustic.record_target(room("SISO"), "sine")
    res = acoustic.measured_in_the_loop(rig, pid.model, target, dfid.PTFxLMS(pid.model), 10)
    assert res.reduction_db[0] > 20
    assert res.drives.shape == (res.replication.accepted.sum(), 100_000, 1)
    # The aligned time-domain NEE follows the spectral one for a sine (7.3.2.1).
    assert res.nee_db[-1, 0] < -20


def test_lms_identification_of_a_chirp_needs_a_small_step():
    rig = room("SISO")
    lms = acoustic.identify_paths(rig, seconds=10.0, method="lms")
    fast = acoustic.identify_paths(rig, seconds=10.0, method="lms", safety=0.5, passes=2)
    assert lms.nee_db[0, 0] < -20
    assert fast.nee_db[0, 0] > -5  # the weights track the sweep and forget its start


class _Late(dfid.rig.StandIn):
    """The room, its every acquisition 200 samples later than the room's own latency
    (at most 60 samples): whatever that latency drew, the response lags the model."""

    def __init__(self, rig):
        super().__init__(rig)
        self.rig = rig

    def run(self, drive):
        y = self.rig.run(drive)
        return np.r_[np.zeros((200, y.shape[1])), y[:-200]]


def test_replicating_on_the_room_without_alignment_is_flagged(identified):
    # The shared room's own latency depends on the acquisitions other tests made before
    # this one; within a sample of the model's, it raised no warning.
    rig, pid = identified("SISO")
    target, _ = acoustic.record_target(room("SISO"), "sine")
    with pytest.warns(dfid.LagWarning, match="AlignedRig"):
        dfid.replicate(_Late(rig), target, dfid.PTFxLMS(pid.model), 2)
