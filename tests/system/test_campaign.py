"""Campaign folders never get stuck: a failed start is replaced, a resumed campaign may
change its budget, stop criteria and limits (recorded), export refuses a drive nobody means,
files are readable by others, clipping is recorded per run."""

from __future__ import annotations

import json
import os
import stat

import pytest
from campaigns import LINEAR as BASE

from dfid import DriveLimits, cli
from dfid.campaign import ConfigError, Session, load, start

FLAKY = """
from dfid import benches
from dfid.exceptions import DaqError


class Flaky:
    def __init__(self, fail_after):
        self.inner = benches.linear()
        vars(self).update(
            fs=self.inner.fs,
            n_inputs=1,
            n_outputs=1,
            input_names=("F",),
            output_names=("y",),
            input_units=("N",),
            output_units=("m",),
        )
        self.calls, self.fail_after = 0, fail_after

    def run(self, drive):
        self.calls += 1
        if self.calls > self.fail_after:
            raise DaqError("the amplifier tripped")
        return self.inner.run(drive)


def make(fail_after=1000):
    return Flaky(fail_after)
"""


def _campaign(tmp_path, text):
    path = tmp_path / "camp.toml"
    path.write_text(text)
    return path


def test_a_campaign_that_fails_before_its_first_run_is_replaced(tmp_path, capsys):
    import numpy as np

    from dfid import benches, io

    (tmp_path / "rigs.py").write_text(FLAKY)
    clean = benches.linear()
    target = benches.service_target(clean, seconds=6.0)
    io.write(tmp_path / "t.npz", io.TimeHistory(target, clean.fs, ["y"], ["m"]))
    drive = np.random.default_rng(0).standard_normal((6000, 1)) * 3000 - 5000
    io.write(tmp_path / "d.npz", io.TimeHistory(drive, clean.fs, ["F"], ["N"]))
    text = (
        '[rig]\nfactory = "rigs:make"\n[rig.options]\nfail_after = 1\n'
        '[target]\nfile = "t.npz"\n[model]\ndrive = "d.npz"\ntaps = 200\n'
        '[method]\nname = "newton"\n[run]\niterations = 3\n'
    )
    path = _campaign(tmp_path, text)
    # Identification runs, then the rig fails on run 0: the session is marked failed.
    assert cli.main(["replicate", str(path), "-q"]) == 2
    assert "amplifier tripped" in capsys.readouterr().err
    folder = tmp_path / "camp-session"
    manifest = json.loads((folder / "manifest.json").read_text())
    assert manifest["status"] == "failed" and "amplifier tripped" in manifest["message"]
    assert manifest["runs"] == []
    # Fixed, the campaign runs in the same folder: the run-less session is replaced.
    path.write_text(text.replace("fail_after = 1", "fail_after = 100"))
    assert cli.main(["replicate", str(path)]) == 0
    assert "replacing the session" in capsys.readouterr().err
    session = Session.open(folder)
    assert len(session.runs) == 3 and session.manifest["status"] == "finished"
    # A session with recorded runs is never replaced.
    assert cli.main(["replicate", str(path), "-q"]) == 2
    assert "dfid resume" in capsys.readouterr().err


def test_a_failure_during_the_runs_is_marked_and_resumable(tmp_path, capsys):
    (tmp_path / "rigs.py").write_text(FLAKY)
    text = BASE.format(iterations=6).replace('bench = "linear"', 'factory = "rigs:make"')
    text = text.replace("[target]\nservice = true", '[target]\nfile = "t.npz"')
    text = text.replace("seconds = 6.0", 'drive = "d.npz"')
    import numpy as np

    from dfid import benches, io

    clean = benches.linear()
    io.write(
        tmp_path / "t.npz",
        io.TimeHistory(benches.service_target(clean, seconds=6.0), clean.fs, ["y"], ["m"]),
    )
    drive = np.random.default_rng(0).standard_normal((6000, 1)) * 3000 - 5000
    io.write(tmp_path / "d.npz", io.TimeHistory(drive, clean.fs, ["F"], ["N"]))
    path = _campaign(tmp_path, text + "[rig.options]\nfail_after = 3\n")
    assert cli.main(["replicate", str(path), "-q"]) == 2
    folder = tmp_path / "camp-session"
    session = Session.open(folder)
    assert session.manifest["status"] == "failed" and len(session.runs) == 2
    capsys.readouterr()


def test_resume_may_change_the_budget_stop_and_limits_and_records_it(tmp_path, capsys):
    path = _campaign(tmp_path, BASE.format(iterations=2))
    assert cli.main(["replicate", str(path), "-q"]) == 0
    folder = tmp_path / "camp-session"
    more = tmp_path / "more.toml"
    more.write_text(
        BASE.format(iterations=4) + "tol_db = -300.0\n[limits]\nmin = -40000.0\nmax = 40000.0\n"
    )
    assert cli.main(["resume", str(folder), "--config", str(more)]) == 0
    assert "changes [limits], [run] from run 2 on" in capsys.readouterr().err
    session = Session.open(folder)
    assert len(session.runs) == 4
    (amendment,) = session.manifest["amendments"]
    assert amendment["at_run"] == 2
    assert amendment["before"]["run"] == {"iterations": 2}
    assert amendment["after"]["limits"] == {"min": -40000.0, "max": 40000.0}
    assert session.manifest["config"]["run"]["iterations"] == 4
    assert (folder / "config.toml").read_text() == more.read_text()
    # The model (or the rig, the target, the method) is what the runs were made with.
    other = tmp_path / "other.toml"
    other.write_text(BASE.format(iterations=6).replace("taps = 200", "taps = 300"))
    assert cli.main(["resume", str(folder), "--config", str(other)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"{other}: [model]: differs" in err
    assert len(Session.open(folder).runs) == 4


def test_export_refuses_a_session_with_no_run_after_the_zero_drive(tmp_path, capsys):
    path = _campaign(tmp_path, BASE.format(iterations=1))
    assert cli.main(["replicate", str(path), "-q"]) == 0
    capsys.readouterr()
    assert cli.main(["export", str(tmp_path / "camp-session")]) == 2
    assert "no accepted run after run 0" in capsys.readouterr().err
    assert not (tmp_path / "camp-session" / "drive.drv").exists()


@pytest.mark.slow
def test_session_files_and_exports_are_readable_by_others(tmp_path):
    old = os.umask(0o022)
    try:
        path = _campaign(tmp_path, BASE.format(iterations=2))
        assert cli.main(["replicate", str(path), "-q"]) == 0
        folder = tmp_path / "camp-session"
        assert cli.main(["export", str(folder), "--out", str(tmp_path / "drive.drv")]) == 0
        assert cli.main(["report", str(folder)]) == 0
        files = [tmp_path / "drive.drv", *folder.glob("*.*"), *folder.glob("*/*.*")]
        for f in files:
            if f.name == ".lock":
                continue
            assert stat.S_IMODE(f.stat().st_mode) == 0o644, f
    finally:
        os.umask(old)


@pytest.mark.slow
def _identification_within(folder, limits: DriveLimits) -> str:
    """``[model] drive``: the linear bench's identification drive clipped to ``limits``, so
    that identification keeps them too."""
    from dfid import benches, io

    rig = benches.BENCHES["linear"].make()
    drive = limits.clip(benches.BENCHES["linear"].drive(rig, 6.0, 7), rig.fs)
    io.write(folder / "ident.npz", io.TimeHistory(drive, rig.fs))
    return 'drive = "ident.npz"\n'


def test_clipped_runs_are_recorded_and_reported(tmp_path, capsys):
    limits = "[limits]\nmin = -1000.0\nmax = 30000.0\nclip = true\n"
    within = _identification_within(tmp_path, DriveLimits(min=-1000.0, max=30000.0))
    planned = tmp_path / "planned"
    planned.mkdir()
    _identification_within(planned, DriveLimits(min=-1000.0, max=30000.0))
    plan = 'name = "newton"\nplan_limits = true\n'
    base = BASE.format(iterations=3).replace("seconds = 6.0\n", within)
    path = _campaign(planned, base.replace('name = "newton"\n', plan) + limits)
    assert cli.main(["replicate", str(path), "-q"]) == 0
    assert "runs clipped" not in capsys.readouterr().out  # Newton plans within the limits
    session = Session.open(planned / "camp-session")
    runs = session.runs
    assert [r["clipped"] for r in runs] == [False, False, False]
    for i in range(len(runs)):
        DriveLimits(min=-1000.0, max=30000.0).check(session.load_run(i)["drive"], 1000.0)
    path = _campaign(tmp_path, base + limits)  # the default: the loop clips
    assert cli.main(["replicate", str(path), "-q"]) == 0
    assert "runs clipped to the limits" in capsys.readouterr().out
    folder = tmp_path / "camp-session"
    runs = Session.open(folder).runs
    assert [r["clipped"] for r in runs] == [False, True, True]
    assert cli.main(["report", str(folder)]) == 0
    summary = (folder / "report" / "summary.md").read_text()
    assert "Runs clipped to the drive limits: 1, 2." in summary
    assert "| TRAC |" in summary and "- global SRS error, maximax, Q = 10: " in summary
    assert runs[-1]["acceptance"]["global_rms_db"] >= 0
    t0, t1 = runs[-1]["judged"]["global_rms_db"]
    assert (
        "global RMS error, 1 s frames: " in summary
        and f"(judged over {t0:.1f}-{t1:.1f} s)" in summary
    )
    assert " Hz)" in summary.split("global ASD error")[1].splitlines()[0]
    assert "| 1 | yes | yes |" in summary


QUARTER = """
[rig]
bench = "quarter_car"

[target]
file = "lap.npz"

[model]
taps = 2000
seconds = 60.0

[run]
iterations = 6

[response_limits]
warn_peak = {warn}
abort_peak = {abort}
"""


def test_an_abort_level_below_the_target_ends_aborted_keeps_every_run_and_resumes(tmp_path, capsys):
    import numpy as np

    from dfid import benches, io

    # A road load in the band the bench's identification drive covers (2-50 Hz); the body's
    # 1.2 Hz mode rings for seconds, hence the long model.
    rig = benches.quarter_car()
    target = rig.run(benches.BENCHES["quarter_car"].drive(rig, 10.0, 3))
    io.write(tmp_path / "lap.npz", io.TimeHistory(target, rig.fs))
    peak = np.abs(target).max(axis=0)
    low = tmp_path / "quarter.toml"
    low.write_text(QUARTER.format(warn=(0.5 * peak).tolist(), abort=(0.9 * peak).tolist()))
    assert cli.main(["replicate", str(low), "-q"]) == 3
    out = capsys.readouterr().out
    assert "aborted: run 1's response went over an abort level" in out
    assert "dfid resume" in out
    folder = tmp_path / "quarter-session"
    session = Session.open(folder)
    assert session.manifest["status"] == "aborted"
    runs = session.runs
    assert [r["aborted"] for r in runs] == [False, True]
    assert [r["accepted"] for r in runs] == [True, False]
    assert runs[1]["response_events"][0]["aborts"] and runs[1]["response_events"][0]["warnings"]
    aborting = session.load_run(1)["drive"]  # nothing lost: the aborting run is on disk
    assert np.abs(aborting).max() > 0
    summary_before = session.manifest["message"]

    high = tmp_path / "raised.toml"
    high.write_text(QUARTER.format(warn=(2 * peak).tolist(), abort=(3 * peak).tolist()))
    assert cli.main(["resume", str(folder), "--config", str(high), "-q"]) == 0
    session = Session.open(folder)
    assert session.manifest["status"] == "finished"
    assert list(session.manifest["amendments"][0]["after"]) == ["response_limits"]
    assert len(session.runs) == 6 and not any(r["aborted"] for r in session.runs[2:])
    assert not np.array_equal(session.load_run(2)["drive"], aborting)  # not replayed as is
    assert max(session.runs[session.best_run()]["metrics"]["nee_db"]) < -30
    assert "aborted" in summary_before
    assert cli.main(["report", str(folder)]) == 0
    assert "Runs aborted: 1." in (folder / "report" / "summary.md").read_text()


def test_a_ramped_campaign_records_its_levels_and_resumes_bit_for_bit(tmp_path):
    import numpy as np

    text = BASE.format(iterations=5).replace("[run]\n", "[run]\nramp = [0.25, 0.5]\n")
    whole = tmp_path / "whole"
    whole.mkdir()
    assert cli.main(["replicate", str(_campaign(whole, text)), "-q"]) == 0
    straight = Session.open(whole / "camp-session")
    assert [r["level"] for r in straight.runs] == [0.25, 0.25, 0.5, 1.0, 1.0]
    parts = tmp_path / "parts"
    parts.mkdir()
    path = _campaign(parts, text)
    assert cli.main(["replicate", str(path), "-q", "--iterations", "3"]) == 0
    folder = parts / "camp-session"
    with pytest.raises(Exception, match="ramp run at 0.5"):
        Session.open(folder).exportable_run()
    assert cli.main(["resume", str(folder), "-q", "--iterations", "5"]) == 0
    resumed = Session.open(folder)
    for a, b in zip(straight.runs, resumed.runs, strict=True):
        assert a["level"] == b["level"]
        np.testing.assert_array_equal(
            straight.load_run(a["run"])["drive"], resumed.load_run(b["run"])["drive"]
        )
    assert resumed.exportable_run() == 4


def _spy_runs(monkeypatch) -> list[int]:
    """Count every drive any simulated rig plays."""
    from dfid.rig import SimulatedRig

    played: list[int] = []
    run = SimulatedRig.run

    def spy(self, drive):
        played.append(len(drive))
        return run(self, drive)

    monkeypatch.setattr(SimulatedRig, "run", spy)
    return played


def test_an_identification_drive_over_the_campaigns_limits_is_never_played(
    tmp_path, monkeypatch, capsys
):
    played = _spy_runs(monkeypatch)
    cfg = tmp_path / "qc.toml"
    cfg.write_text(
        '[rig]\nbench = "quarter_car"\n[target]\nlap = true\n[model]\ntaps = 200\n'
        "seconds = 6.0\n[limits]\nmin = [-1000.0, -0.005]\nmax = [1000.0, 0.005]\n"
        "max_rate = [1e5, 1.0]\n[run]\niterations = 2\n"
    )
    assert cli.main(["replicate", str(cfg), "-q"]) == 2
    err = capsys.readouterr().err
    assert "quarter_car bench's identification drive exceeds [limits] limits" in err
    assert "not played" in err and "qc.toml" in err and "give [model] drive" in err
    assert len(played) == 1  # the lap target was recorded, and nothing else played
    assert not (tmp_path / "qc-session").exists()


def test_an_identification_file_over_the_rigs_own_limits_is_never_played(tmp_path, monkeypatch):
    import numpy as np

    from dfid import DriveLimitError, benches, io

    played = _spy_runs(monkeypatch)
    drive = np.zeros((3000, 7))
    drive[1000, 4] = -15.7e3  # an aero loader past the rig's -8 kN
    io.write(tmp_path / "ident.csv", io.TimeHistory(drive, 1000.0))
    cfg = tmp_path / "car.toml"
    cfg.write_text(
        '[rig]\nbench = "seven_post"\n[target]\nservice = true\n'
        '[model]\ntaps = 50\ndrive = "ident.csv"\n'
    )
    with pytest.raises(
        DriveLimitError, match=r"\[model\] drive ident.csv exceeds the rig.s.*bring the file within"
    ):
        start(load(cfg), tmp_path / "s")
    assert len(played) == 1 and 3000 not in played  # the service target only
    assert benches.seven_post().limits.violations(drive, 1000.0)


def test_a_limits_list_of_the_wrong_length_is_found_before_the_rig_plays(tmp_path, monkeypatch):
    played = _spy_runs(monkeypatch)
    cfg = tmp_path / "qc.toml"
    head = '[rig]\nbench = "quarter_car"\n[target]\nlap = true\n[model]\ntaps = 200\n'
    for table, says in (
        ("[limits]\nmax = [1e4, 0.1, 0.1]\n", r"qc.toml: \[limits\]: max has 3 values.*2 inputs"),
        ("[response_limits]\nabort_peak = [0.1, 0.1]\n", r"abort_peak has 2 values.*3 outputs"),
    ):
        cfg.write_text(head + table)
        with pytest.raises(ConfigError, match=says):
            start(load(cfg), tmp_path / "s")
    assert played == []


@pytest.mark.slow
def test_a_target_beyond_the_limits_is_flagged_before_run_1_and_in_the_report(tmp_path, capsys):

    from dfid import benches, io

    rig = benches.quarter_car()
    drive = benches.BENCHES["quarter_car"].drive(rig, 10.0, 3)
    io.write(tmp_path / "lap.npz", io.TimeHistory(50 * rig.run(drive), rig.fs))
    text = QUARTER.split("[response_limits]")[0].replace("iterations = 6", "iterations = 2")
    limits = "[limits]\nmin = [-20000.0, -0.1]\nmax = [20000.0, 0.1]\n"
    path = _campaign(tmp_path, text + limits)
    cli.main(["replicate", str(path), "-q"])
    assert "the model says the target is beyond the drive limits" in capsys.readouterr().err
    folder = tmp_path / "camp-session"
    run0 = Session.open(folder).runs[0]
    assert any("max of 2e+04" in f for f in run0["reach"]), run0["reach"]
    assert cli.main(["report", str(folder)]) == 0
    summary = (folder / "report" / "summary.md").read_text()
    assert "Before run 1 the model said the target is beyond the drive limits" in summary


@pytest.mark.parametrize(
    "method, now, then",
    [
        (
            "newton",
            {"ridge": 1e-6},
            {"regularization": 1e-6},
        ),
        (
            "freq_ilc",
            {"rule": "tikhonov", "ridge": 0.03 * 0.03},
            {"regularization": "tikhonov", "lam": 0.03},
        ),
    ],
)
def test_a_session_with_the_old_names_of_the_regularization_resumes_bit_for_bit(
    tmp_path, capsys, method, now, then
):
    """``regularization`` meant λ to Newton ILC but a rule to frequency ILC (and ``lam`` was
    relative to s₁, not s₁²): the options are now ``ridge`` and ``rule``. A session an
    earlier dfid recorded under the old names still opens, and resumes replaying its runs
    bit for bit; a campaign file with an old name is refused in one line that says what it
    is now."""
    options = "".join(f"{k} = {json.dumps(v)}\n" for k, v in now.items())
    text = BASE.format(iterations=3).replace('name = "newton"', f'name = "{method}"\n{options}')
    path = tmp_path / "camp.toml"
    path.write_text(text)
    assert cli.main(["replicate", str(path), "-q"]) == 0
    folder = tmp_path / "camp-session"
    manifest = json.loads((folder / "manifest.json").read_text())
    manifest["config"]["method"] = {"name": method, **then}  # as the earlier dfid wrote it
    (folder / "manifest.json").write_text(json.dumps(manifest))
    capsys.readouterr()
    assert cli.main(["resume", str(folder), "--iterations", "5", "-q"]) == 0, capsys.readouterr()
    assert len(Session.open(folder).runs) == 5  # 3 replayed, each drive bit for bit, 2 new
    old = tmp_path / "old.toml"
    key, value = next(iter(then.items()))
    old.write_text(text.replace(f"{next(iter(now))} = ", "x_ = ").replace("x_ = ", f"{key} = "))
    with pytest.raises(ConfigError, match=rf"\[method\] {key}: is now {next(iter(now))}"):
        load(old)


def test_a_damaged_old_name_in_a_session_is_refused_not_a_crash():
    from dfid.campaign import parse
    from dfid.campaign.spec import migrate

    raw = {"rig": {"bench": "linear"}, "target": {"service": True}}
    damaged = {**raw, "method": {"name": "freq_ilc", "lam": "x"}}
    with pytest.raises(ConfigError, match=r"\[method\] ridge"):
        parse(migrate(damaged))
    assert migrate(raw) == raw and migrate({**raw, "method": {"name": "pt"}})["method"] == {
        "name": "pt"
    }
