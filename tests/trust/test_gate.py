"""The measurement gate: each check catches its fault, a healthy measurement passes, a
failed one is acquired again or refused with the channel and the check, and no method,
identification or session ever sees a broken record."""

from __future__ import annotations

import numpy as np
import pytest

import dfid
from dfid import benches, cli, faults, gate, ident, seven_post
from dfid.gate import DEFAULT_GATE, MeasurementGate, gains_of
from dfid.latency import shift_of

FS = 1000.0


@pytest.fixture(scope="module")
def linear():
    rig = benches.linear().with_noise(40.0, seed=3)
    spec = benches.BENCHES["linear"]
    drive = spec.drive(rig, spec.seconds, 7)
    model = ident.lstsq(drive, rig.run(drive), spec.taps, fs=rig.fs, ridge=spec.ridge)
    u = spec.drive(rig, 10.0, 99)
    last = (0.95 * u, rig.run(0.95 * u))
    return rig, model, u, last


def checks(rig, model, u, last, y):
    p, local = MeasurementGate.predict(model, u, last)
    return [f.check for f in DEFAULT_GATE.inspect(u, y, rig.fs, prediction=p, local=local)]


def test_a_healthy_measurement_passes(linear):
    rig, model, u, last = linear
    for _ in range(5):
        assert checks(rig, model, u, last, rig.run(u)) == []


@pytest.mark.parametrize(
    "fault,check",
    [
        ("dropout", "dropout"),
        ("stuck", "dropout"),
        ("latency", "latency"),
        ("gain", "gain"),
        ("nan", "non-finite"),
    ],
)
def test_each_injected_fault_is_caught_by_its_check(linear, fault, check):
    rig, model, u, last = linear
    faulty = faults.FaultyRig(rig, fault, seed=1)
    for _ in range(5):
        assert check in checks(rig, model, u, last, faulty.run(u))


def test_a_silent_record_is_dead_and_a_quiet_drive_passes():
    drive = np.random.default_rng(0).standard_normal((2000, 2))
    found = DEFAULT_GATE.inspect(drive, np.zeros((2000, 3)), FS)
    assert [(f.channel, f.check) for f in found] == [(0, "dead"), (1, "dead"), (2, "dead")]
    assert DEFAULT_GATE.inspect(np.zeros((2000, 2)), np.zeros((2000, 3)), FS) == []


def test_a_held_drive_may_hold_the_response_but_a_moving_one_may_not():
    """A static rig holds its response while the drive holds (a clipped stretch): no
    dropout. The same flat stretch while the drive moves is one."""
    t = np.arange(4000) / FS
    drive = np.sin(2 * np.pi * 3 * t)[:, None]
    held = drive.copy()
    held[1000:1500] = held[1000]
    assert DEFAULT_GATE.inspect(held, 2 * held, FS) == []
    response = 2 * drive
    response[1000:1500] = response[1000]
    (finding,) = DEFAULT_GATE.inspect(drive, response, FS)
    assert finding.check == "dropout" and "from sample 1000" in finding.detail


def test_a_drive_held_at_a_limit_passes_though_the_model_predicts_a_ripple():
    """A drive planned to rest at a limit holds a settled rig's response exactly, while an
    FIR model's prediction ripples there (its tail still rings): a rig that settled, not a
    dropout. The same flat response while the drive moves is one, the ripple or not."""
    t = np.arange(4000) / FS
    drive = np.sin(2 * np.pi * 3 * t)[:, None]
    drive[1000:1500] = -1.0  # at the limit
    response = 2 * drive
    response[1000:1501] = -2.0  # answers the drive's move off the limit a sample late
    ripple = 2 * drive + 0.05 * np.sin(2 * np.pi * 40 * t)[:, None]
    assert DEFAULT_GATE.inspect(drive, response, FS, prediction=ripple) == []
    moving = np.sin(2 * np.pi * 3 * t)[:, None]
    (finding,) = DEFAULT_GATE.inspect(moving, response, FS, prediction=ripple)
    assert finding.check == "dropout" and "from sample 1000" in finding.detail


def test_a_quiet_stretch_the_converter_rounds_to_zero_is_not_a_dropout():
    """A 14-bit converter reads a speech pause under half a step as exact zeros while the
    model predicts a ripple a third of a step high: the converter could not show it. A
    dropout to zeros in the loud part is still one, the converter's step known or not."""
    step = 5.0 / 2**14
    t = np.arange(4000) / FS
    drive = np.sin(2 * np.pi * 3 * t)[:, None]
    prediction = 0.01 * drive  # 33 steps
    prediction[1000:1500] = step / 3 * np.sin(2 * np.pi * 50 * t[1000:1500])[:, None]
    response = np.round(prediction / step) * step
    assert not response[1000:1500].any()
    assert DEFAULT_GATE.inspect(drive, response, FS, prediction=prediction, resolution=step) == []
    (finding,) = DEFAULT_GATE.inspect(drive, response, FS, prediction=prediction)
    assert finding.check == "dropout"
    dropped = response.copy()
    dropped[2500:2700] = 0.0
    (finding,) = DEFAULT_GATE.inspect(drive, dropped, FS, prediction=prediction, resolution=step)
    assert finding.check == "dropout" and "from sample 2500" in finding.detail


def test_a_stand_in_reads_through_to_its_rigs_converter():
    from dfid.acoustic import AlignedRig
    from dfid.daq import AcousticRoom

    room = AcousticRoom(seed=0)
    model = dfid.FirModel(room.impulse_response(64), room.fs)
    aligned = AlignedRig(room, model)
    assert aligned.resolution == room.resolution == 5.0 / 2**14
    assert aligned.full_scale == room.full_scale == 2.5
    bench = AlignedRig(dfid.benches.linear(), model)
    assert not hasattr(bench, "resolution") and not hasattr(bench, "full_scale")


def test_leading_silence_is_latency_not_a_dropout():
    t = np.arange(4000) / FS
    drive = np.sin(2 * np.pi * 5 * t)[:, None]
    response = np.r_[np.zeros((300, 1)), drive[:-300]]
    assert DEFAULT_GATE.inspect(drive, response, FS) == []


def test_full_scale_from_the_gate_or_the_rig():
    t = np.arange(2000) / FS
    y = np.clip(1.005 * np.sin(2 * np.pi * 5 * t), -1, 1)[:, None]  # clipped 6 samples a peak
    drive = np.sin(2 * np.pi * 5 * t)[:, None]
    assert DEFAULT_GATE.inspect(drive, y, FS) == []  # too short for a dropout
    assert [f.check for f in DEFAULT_GATE.inspect(drive, y, FS, full_scale=1.0)] == ["full-scale"]
    assert [f.check for f in MeasurementGate(full_scale=1.0).inspect(drive, y, FS)] == [
        "full-scale"
    ]


def test_gains_and_shifts_against_their_definitions():
    rng = np.random.default_rng(4)
    p = np.cumsum(rng.standard_normal((8000, 2)), axis=0)
    p -= p.mean(axis=0)
    y = p * [2.0, 0.5] + 0.01 * rng.standard_normal(p.shape) * p.std(axis=0)
    np.testing.assert_allclose(gains_of(y, p, 0.1), [2.0, 0.5], rtol=1e-3)
    assert np.isnan(gains_of(rng.standard_normal(p.shape), p, 0.1)).all()  # unrelated
    shifted = np.r_[np.zeros((12, 2)), p[:-12]]
    assert shift_of(shifted, p, FS) == 12
    assert shift_of(p, p, FS) == 0


def test_a_shift_by_whole_periods_of_a_sine_record_is_not_placed():
    """Two tones repeat themselves every 245 samples at 12 kHz (2.04 periods of 100 Hz,
    8.98 of 440 Hz): a measurement whose phases moved a little can correlate best there,
    which is no latency (the acoustic matrix's MIMO sine stopped on it). The same mixture
    with noise in it places its true shift."""
    fs = 12_000.0
    t = np.arange(60_000) / fs
    tones = np.sin(2 * np.pi * 100 * t) + 0.6 * np.sin(2 * np.pi * 440 * t)
    p = np.column_stack([tones, tones])
    moved = np.column_stack([np.roll(tones, 245), np.roll(tones, 245)])
    assert shift_of(moved, p, fs) is None
    noise = np.random.default_rng(5).standard_normal(p.shape)
    q = p + noise
    assert shift_of(np.roll(q, 245, axis=0), q, fs) == 245


def test_predict_says_how_well_the_model_predicted_the_last_measurement(linear):
    rig, model, u, last = linear
    p, local = MeasurementGate.predict(model, u, last)
    error = last[1] - model.simulate(last[0])
    np.testing.assert_allclose(local.expected, last[1] + model.simulate(u - last[0]))
    np.testing.assert_allclose(
        local.miss, np.linalg.norm(error, axis=0) / np.linalg.norm(last[1], axis=0), rtol=1e-9
    )
    assert local.miss.max() < 1 / gate.MISS_FACTOR  # a good model: the band is the change's


@pytest.mark.slow
def test_a_channel_the_model_cannot_predict_is_not_a_sensor_fault():
    """The healthy 7-post with a model from a 10 s identification: on s_FL and its
    neighbours the model misses the last run by -3 to +10 dB, and Newton's second run
    failed the gain check three times (DaqError) before the band took the miss in."""
    rig = benches.seven_post()
    target = benches.service_target(rig, seconds=10.0, seed=0)
    excite = seven_post.identification_drive(10.0, seed=1)
    model = ident.lstsq(excite, rig.run(excite), 1000, fs=FS, ridge=1e-4)
    result = dfid.replicate(rig, target, dfid.NewtonILC(model), 3)
    assert result.runs == 3 and not result.gate_events


class Flaky:
    """A rig whose first ``bad`` acquisitions come back as zeros (a sound card's silence)."""

    def __init__(self, rig, bad):
        self.rig, self.bad, self.calls = rig, bad, 0
        for name in dfid.rig.CHANNEL_ATTRIBUTES:
            setattr(self, name, getattr(rig, name))

    def run(self, drive):
        self.calls += 1
        y = self.rig.run(drive)
        return np.zeros_like(y) if self.calls <= self.bad else y


def test_acquire_measures_again_and_then_refuses_naming_channel_and_check(linear):
    rig, model, u, _ = linear
    flaky = Flaky(rig, 2)
    y, record = DEFAULT_GATE.acquire(flaky, u, model=model)
    assert flaky.calls == 3 and record["retries"] == 2 and np.any(y)
    assert all("dead" in f[0] for f in record["failed"])
    with pytest.raises(dfid.DaqError, match=r"failed the gate 3 times.*channel 0: dead.*\(y\)"):
        DEFAULT_GATE.acquire(Flaky(rig, 3), u, model=model)
    y, record = MeasurementGate(retries=0).acquire(Flaky(rig, 0), u)
    assert record == {"retries": 0, "failed": []}


def test_the_method_never_sees_a_broken_record(linear):
    """Faults on half the runs: every one is measured again, the method learns only from
    good records, and the result lists what was caught."""
    rig, model, _, _ = linear
    target = benches.service_target(benches.linear())[:10_000]
    seen = []

    class Watching(dfid.NewtonILC):
        def update(self, drive, response, error):
            seen.append((np.array(drive), np.array(response)))
            return super().update(drive, response, error)

    faulty = faults.FaultyRig(rig, "dropout", faulty=0.5, seed=2)
    result = dfid.replicate(faulty, target, Watching(model), 6)
    assert result.gate_events and sum(faulty.faulted) >= len(result.gate_events)
    assert all(ev["retries"] >= 1 and "dropout" in ev["failed"][0][0] for ev in result.gate_events)
    for u, y in seen:
        assert DEFAULT_GATE.inspect(u, y, FS) == []
    # Without the gate, the broken records reach the method.
    seen.clear()
    faulty = faults.FaultyRig(rig, "dropout", faulty=0.5, seed=2)
    dfid.replicate(faulty, target, Watching(model), 6, gate=None, relax=False)
    assert any(DEFAULT_GATE.inspect(u, y, FS) for u, y in seen)


def test_the_gate_refuses_bad_options():
    for bad in ({"retries": -1}, {"retries": 1.5}, {"dropout": 0}, {"lag": float("nan")}):
        with pytest.raises(dfid.ParameterError):
            MeasurementGate(**bad)
    with pytest.raises(dfid.ParameterError, match="full_scale"):
        MeasurementGate(full_scale=[1.0, -1.0])
    with pytest.raises(dfid.ParameterError, match="gate must be"):
        dfid.replicate(
            benches.linear(),
            np.ones((100, 1)),
            dfid.NewtonILC(dfid.FirModel(np.ones((1, 1, 4)), 1000.0)),
            2,
            gate="strict",
        )
    with pytest.raises(dfid.ParameterError, match="fault must be one of"):
        faults.FaultyRig(benches.linear(), "smoke")


CAMPAIGN = """
[rig]
factory = "silentrig:make"
[target]
file = "target.npz"
[model]
drive = "drive.npz"
taps = 200
[run]
iterations = 3
"""

SILENT_RIG = """
import numpy as np
from dfid import benches


class Silent:
    def __init__(self):
        self.rig = benches.linear()
        for name in ("fs", "n_inputs", "n_outputs", "input_names", "input_units",
                     "output_names", "output_units"):
            setattr(self, name, getattr(self.rig, name))

    def run(self, drive):
        return np.zeros((np.shape(drive)[0], 1))  # the sound card's silence


def make():
    return Silent()
"""


def test_a_campaign_on_a_silent_rig_fails_before_identifying_from_nothing(tmp_path, capsys):
    from dfid import io

    (tmp_path / "silentrig.py").write_text(SILENT_RIG)
    rig = benches.linear()
    io.write(
        tmp_path / "drive.npz", io.TimeHistory(benches.spring_identification_drive(6.0), rig.fs)
    )
    io.write(tmp_path / "target.npz", io.TimeHistory(benches.service_target(rig)[:6000], rig.fs))
    (tmp_path / "c.toml").write_text(CAMPAIGN)
    assert cli.main(["replicate", str(tmp_path / "c.toml"), "-q"]) == 2
    err = capsys.readouterr().err
    assert "the identification's measurement failed the gate 3 times" in err
    assert "channel 0: dead" in err and "Traceback" not in err
    assert not (tmp_path / "c-session").exists()
    (tmp_path / "c.toml").write_text(CAMPAIGN + "[gate]\ncheck = false\n")
    assert cli.main(["replicate", str(tmp_path / "c.toml"), "-q"]) != 0  # the model is zero


FAULTY_RIG = """
from dfid import benches, faults


def make():
    return faults.FaultyRig(benches.linear().with_noise(40.0, seed=1), "dropout", faulty=0.4,
                            seed=5)
"""


def test_a_campaign_records_and_reports_what_the_gate_measured_again(tmp_path):
    from dfid import io
    from dfid.campaign import Session

    (tmp_path / "faultyrig.py").write_text(FAULTY_RIG)
    rig = benches.linear()
    io.write(
        tmp_path / "drive.npz", io.TimeHistory(benches.spring_identification_drive(6.0), rig.fs)
    )
    io.write(tmp_path / "target.npz", io.TimeHistory(benches.service_target(rig)[:6000], rig.fs))
    (tmp_path / "c.toml").write_text(
        CAMPAIGN.replace("silentrig", "faultyrig").replace("iterations = 3", "iterations = 6")
        + "[gate]\nretries = 4\n"
    )
    assert cli.main(["replicate", str(tmp_path / "c.toml"), "-q"]) == 0
    session = Session.open(tmp_path / "c-session")
    again = [r for r in session.runs if r.get("gate")]
    assert again and all("dropout" in r["gate"]["failed"][0][0] for r in again)
    for r in range(len(session.runs)):
        run = session.load_run(r)
        assert DEFAULT_GATE.inspect(run["drive"], run["response"], rig.fs) == []
    assert cli.main(["report", str(session.path)]) == 0
    summary = (session.path / "report" / "summary.md").read_text()
    assert "measured again after failing the measurement gate" in summary
    table = summary.split("## Runs\n\n")[1].split("\n\n")[0].splitlines()
    head = [c.strip() for c in table[0].strip("|").split("|")]
    column = head.index("measured again")
    for line, run in zip(table[2:], session.runs, strict=True):
        cell = line.strip("|").split("|")[column].strip()
        assert cell == (str(run["gate"]["retries"]) if run.get("gate") else "")
