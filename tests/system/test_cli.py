from __future__ import annotations

import subprocess
import sys

import pytest

from dfid import cli

from conftest import popen_with_ctrl_c


@pytest.mark.slow
def test_demo_leaves_a_session_that_report_export_and_resume_accept(tmp_path, capsys):
    from dfid.campaign import Session

    out = tmp_path / "demo"
    args = ["demo", "--bench", "linear", "--out", str(out), "--passes", "5"]
    assert cli.main([*args, "--newton-runs", "2", "--pt-runs", "3"]) == 0
    printed = capsys.readouterr().out
    assert "| Newton ILC |" in printed and "| PT-Fx-LMS |" in printed
    summary = (out / "report" / "summary.md").read_text()
    assert "| LMS |" in summary and "## Identification" in summary
    for name in ("lms_passes", "frf", "impulse_response", "validation", "replication", "psd"):
        assert (out / "report" / f"{name}.png").stat().st_size > 10_000
    # Newton ILC inverts the linear bench's exact model in one run.
    newton = next(line for line in summary.splitlines() if line.startswith("| Newton ILC |"))
    assert float(newton.split("|")[2]) < -60
    # The linear bench is identified to the FIR truncation floor.
    row = next(line for line in summary.splitlines() if line.startswith("| least squares"))
    assert float(row.split("|")[2]) < -60
    session = Session.open(out)
    assert session.comparisons()["PT-Fx-LMS"].runs
    assert cli.main(["report", str(out), "--out", str(tmp_path / "again")]) == 0
    assert (tmp_path / "again" / "summary.md").read_text() == summary
    assert cli.main(["export", str(out), "--format", "csv"]) == 0
    assert cli.main(["resume", str(out), "--iterations", "4", "-q"]) == 0
    # A second demo into the same folder replaces its own session, never another one.
    assert cli.main([*args, "--newton-runs", "1", "--method", "newton"]) == 0
    assert len(Session.open(out).runs) == 2 and not (out / "compare-pt").exists()
    capsys.readouterr()
    other = tmp_path / "campaign"
    assert cli.main(["replicate", str(_campaign_file(tmp_path)), "--session", str(other)]) == 0
    assert cli.main(["demo", "--bench", "linear", "--out", str(other)]) == 2
    assert "not a demo's" in capsys.readouterr().err


def _campaign_file(folder):
    path = folder / "camp.toml"
    path.write_text(CAMPAIGN)
    return path


def test_bad_arguments_exit_with_a_message(tmp_path, capsys):
    assert cli.main(["demo", "--taps", "0", "--out", str(tmp_path)]) == 2
    assert "taps" in capsys.readouterr().err


@pytest.mark.slow
def test_module_entry_point():
    r = subprocess.run([sys.executable, "-m", "dfid", "--version"], capture_output=True, text=True)
    assert r.returncode == 0 and r.stdout.startswith("dfid ")


CAMPAIGN = """
[rig]
bench = "linear"

[target]
service = true

[model]
identify = "lstsq"
taps = 300
seconds = 8.0

[method]
name = "newton"

[limits]
min = -30000.0
max = 10000.0

[run]
iterations = 4
tol_db = -300.0

[stop]
pseudo_damage = 0.001
rms_ratio_db = 0.01
"""


@pytest.mark.slow
def test_replicate_report_export_resume(tmp_path, capsys):
    import numpy as np

    from dfid import io
    from dfid.campaign import Session

    cfg = tmp_path / "camp.toml"
    cfg.write_text(CAMPAIGN)
    assert cli.main(["replicate", str(cfg), "-q"]) == 0
    folder = tmp_path / "camp-session"
    session = Session.open(folder)
    assert session.manifest["status"] == "finished" and len(session.runs) >= 2
    out = capsys.readouterr().out
    assert "camp-session" in out
    assert cli.main(["replicate", str(cfg), "-q"]) == 2  # the folder holds a session
    assert "dfid resume" in capsys.readouterr().err

    assert cli.main(["report", str(folder)]) == 0
    summary = (folder / "report" / "summary.md").read_text()
    assert "pseudo-damage ratio" in summary and "| NEE (dB) |" in summary
    for name in ("nee_per_run", "max_error", "time_histories", "psd", "impulse_response", "frf"):
        assert (folder / "report" / f"{name}.png").stat().st_size > 10_000

    best = session.drive().data
    for fmt, ext in (
        ("rpc3", ".drv"),
        ("wav", ".wav"),
        ("csv", ".csv"),
        ("npz", ".npz"),
        ("uff", ".uff"),
        ("tdms", ".tdms"),
        ("mdf", ".mf4"),
        ("netcdf", ".nc"),
    ):
        assert cli.main(["export", str(folder), "--format", fmt]) == 0
        back = io.read(folder / f"drive{ext}")
        assert back.data.shape == best.shape
        assert np.allclose(back.data, best, atol=np.abs(best).max() / 30000)
    assert io.read(folder / "drive.drv").names == ("F",)
    assert io.read(folder / "drive.drv").units == ("N",)
    # --out into folders that do not exist yet, or at a folder that does.
    assert cli.main(["export", str(folder), "--out", str(tmp_path / "new/sub/d.drv")]) == 0
    assert io.read(tmp_path / "new/sub/d.drv").data.shape == best.shape
    assert cli.main(["export", str(folder), "--out", str(tmp_path / "new"), "--format", "csv"]) == 0
    assert (tmp_path / "new" / "drive.csv").is_file()
    assert cli.main(["export", str(folder), "--out", f"{tmp_path / 'other'}/"]) == 0
    assert (tmp_path / "other" / "drive.drv").is_file()
    assert not list(tmp_path.rglob("*.tmp"))

    # Resuming a finished session with a larger budget carries on from its last run.
    runs = len(session.runs)
    assert cli.main(["resume", str(folder), "--iterations", str(runs + 2), "-q"]) in (0, 130)
    assert len(Session.open(folder).runs) >= runs


@pytest.mark.slow
def test_ctrl_c_stops_after_the_current_run_and_resume_finishes(tmp_path):
    import os
    import signal
    import time

    from dfid.campaign import Session

    cfg = tmp_path / "long.toml"
    cfg.write_text(
        CAMPAIGN.replace("iterations = 4", "iterations = 400")
        .replace('name = "newton"', 'name = "pt"')
        .split("[stop]")[0]
    )
    proc = popen_with_ctrl_c(
        [sys.executable, "-m", "dfid", "replicate", str(cfg), "-q"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    folder = tmp_path / "long-session"
    deadline = time.time() + 60
    while time.time() < deadline:
        if (folder / "manifest.json").exists() and len(Session.open(folder).runs) >= 3:
            break
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "dfid resume" in out
    assert "stopping after this run; Ctrl-C again to stop now" in err
    session = Session.open(folder)
    assert session.manifest["status"] == "stopped"
    stopped_at = len(session.runs)
    assert f"stopped on Ctrl-C after run {stopped_at - 1}" in out and "callback" not in out
    assert 3 <= stopped_at < 400
    env = dict(os.environ)
    subprocess.run(
        [
            sys.executable,
            "-m",
            "dfid",
            "resume",
            str(folder),
            "--iterations",
            str(stopped_at + 3),
            "-q",
        ],
        check=True,
        env=env,
    )
    assert len(Session.open(folder).runs) == stopped_at + 3


def test_bad_configurations_are_explained(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text('[rig]\nbench = "linear"\n[method]\nname = "magic"\n')
    assert cli.main(["replicate", str(bad)]) == 2
    assert "[method] name: 'magic' is not one of newton" in capsys.readouterr().err
    bad.write_text('[rig]\nbench = "lnear"\n[method]\nname = "pt"\n')
    assert cli.main(["replicate", str(bad)]) == 2
    assert "[rig] bench: 'lnear' is not one of" in capsys.readouterr().err
    bad.write_text("[rig\n")
    assert cli.main(["replicate", str(bad)]) == 2
    assert "not valid TOML" in capsys.readouterr().err
    assert cli.main(["resume", str(tmp_path)]) == 2
    assert "no session" in capsys.readouterr().err


def test_a_users_rig_factory_with_file_target_and_identification_drive(tmp_path):
    import numpy as np

    from dfid import benches, io
    from dfid.campaign import Session

    (tmp_path / "myrigs.py").write_text(
        "from dfid import benches\n"
        "def make(snr_db):\n"
        "    return benches.linear().with_noise(snr_db, seed=1)\n"
    )
    clean = benches.linear()
    target = benches.service_target(clean, seconds=10.0)
    io.write(
        tmp_path / "target.rsp",
        io.TimeHistory(target, clean.fs, ["y"], ["m"]),
        data_type="FLOATING_POINT",
    )
    drive = np.random.default_rng(0).standard_normal((8000, 1)) * 3000 - 5000
    io.write(
        tmp_path / "ident.drv",
        io.TimeHistory(drive, clean.fs, ["F"], ["N"]),
        data_type="FLOATING_POINT",
    )
    (tmp_path / "c.toml").write_text(
        '[rig]\nfactory = "myrigs:make"\n[rig.options]\nsnr_db = 60.0\n'
        '[target]\nfile = "target.rsp"\n'
        '[model]\nidentify = "lstsq"\ndrive = "ident.drv"\ntaps = 300\n'
        '[method]\nname = "newton"\n[run]\niterations = 3\n'
    )
    assert cli.main(["replicate", str(tmp_path / "c.toml"), "-q"]) == 0
    session = Session.open(tmp_path / "c-session")
    assert len(session.runs) == 3
    assert session.runs[-1]["metrics"]["nee_db"][0] < -30
    (tmp_path / "bad.toml").write_text('[rig]\nfactory = "myrigs:nothing"\n[method]\nname = "pt"\n')
    assert cli.main(["replicate", str(tmp_path / "bad.toml"), "-q"]) == 2


@pytest.mark.slow
def test_demo_picks_the_method(tmp_path):
    out = tmp_path / "r"
    args = ["demo", "--bench", "linear", "--out", str(out), "--passes", "2", "--method", "pt"]
    assert cli.main([*args, "--pt-runs", "2"]) == 0
    summary = (out / "report" / "summary.md").read_text()
    assert "| PT-Fx-LMS |" in summary and "| Newton ILC |" not in summary


@pytest.mark.slow
def test_an_acoustic_campaign(tmp_path):
    from dfid.campaign import Session

    (tmp_path / "room.toml").write_text(
        '[rig]\nacoustic = "SISO"\nlayout = "unshifted"\nseed = 0\n'
        '[target]\nacoustic = "sine"\n'
        '[model]\nidentify = "lstsq"\ntaps = 512\nseconds = 5.0\n'
        '[method]\nname = "newton"\n[run]\niterations = 3\n'
    )
    assert cli.main(["replicate", str(tmp_path / "room.toml"), "-q"]) == 0
    session = Session.open(tmp_path / "room-session")
    assert session.manifest["inputs"]["units"] == ["V"]
    first, last = (session.runs[i]["metrics"]["spectral_nee_db"][0] for i in (0, -1))
    assert last < first - 20  # the room's latency and noise: spectral, not time-domain NEE
    assert cli.main(["export", str(tmp_path / "room-session"), "--format", "wav"]) == 0


def test_a_seven_post_campaign_from_a_file(tmp_path):
    from dfid import seven_post
    from dfid.campaign import Session

    cfg = tmp_path / "car.toml"
    cfg.write_text(
        '[rig]\nbench = "seven_post"\n\n[target]\nservice = true\n\n'
        "[model]\ntaps = 200\nseconds = 30.0\n\n"
        '[method]\nname = "pt"\n\n[run]\niterations = 3\n'
    )
    assert cli.main(["replicate", str(cfg), "-q"]) == 0
    session = Session.open(tmp_path / "car-session")
    assert len(session.runs) == 3
    drive = session.drive().data
    assert drive.shape[1] == 7
    seven_post.LIMITS.check(drive, 1000.0)  # the identification and every run within limits
    ident_drive, _ = session.identification()
    seven_post.LIMITS.check(ident_drive, 1000.0)
    assert session.runs[-1]["metrics"]["nee_db"][0] < session.runs[0]["metrics"]["nee_db"][0]


def test_a_warning_at_the_command_line_is_one_line(tmp_path, capsys):
    (tmp_path / "c.toml").write_text(
        '[rig]\nbench = "linear"\nsnr_db = 30.0\n[target]\nservice = true\n'
        '[model]\ntaps = 1000\nridge = 1e-9\n[method]\nname = "pt"\n[run]\niterations = 2\n'
    )  # a fixed tiny ridge on a noisy rig: the fit fits noise ("auto", the default, would not)
    assert cli.main(["replicate", str(tmp_path / "c.toml"), "-q"]) == 0
    lines = [
        line
        for line in capsys.readouterr().err.splitlines()
        if "NoiseFit" in line or "fits noise" in line
    ]
    assert lines and all(
        line.startswith("dfid: warning: the model's largest gain") for line in lines
    )


def test_a_session_folder_that_is_not_there_is_named_so(tmp_path, capsys):
    for command in ("resume", "report", "export"):
        assert cli.main([command, str(tmp_path / "missing")]) == 2
        assert f"{tmp_path / 'missing'} does not exist" in capsys.readouterr().err
    (tmp_path / "camp.toml").write_text("")
    assert cli.main(["report", str(tmp_path / "camp.toml")]) == 2
    assert "is a file, not a session folder" in capsys.readouterr().err


def test_ctrl_c_before_the_first_run_says_nothing_was_kept(tmp_path):
    import signal
    import time

    connecting = tmp_path / "connecting"
    (tmp_path / "slowrig.py").write_text(
        "import pathlib, time\nfrom dfid import benches\n\n\ndef make():\n"
        f"    pathlib.Path({str(connecting)!r}).touch()\n"
        "    time.sleep(30)  # a rig that takes long to connect\n    return benches.linear()\n"
    )
    import numpy as np

    from dfid import io

    for name in ("t.npz", "d.npz"):
        io.write(tmp_path / name, io.TimeHistory(np.ones((2000, 1)), 1000.0))
    cfg = tmp_path / "slow.toml"
    cfg.write_text(
        '[rig]\nfactory = "slowrig:make"\n[target]\nfile = "t.npz"\n'
        '[model]\ntaps = 50\ndrive = "d.npz"\n'
    )
    proc = popen_with_ctrl_c(
        [sys.executable, "-m", "dfid", "replicate", str(cfg)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    assert "identifying the model" in proc.stderr.readline()
    deadline = time.monotonic() + 60
    while not connecting.exists():  # the rig is being made (a busy machine imports slowly)
        assert time.monotonic() < deadline and proc.poll() is None, proc.stderr.read()
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 130, err
    assert "interrupted before the first run: nothing was kept" in err
    assert not (tmp_path / "slow-session").exists()


def test_edit_writes_the_shorter_file_and_its_edit_list_and_says_what_it_kept(tmp_path, capsys):
    import numpy as np

    from dfid import edit, io

    rng = np.random.default_rng(0)
    fs, n = 200.0, 24_000
    data = 0.02 * rng.standard_normal((n, 2))
    for start in (3_000, 11_000, 19_000):  # three 5 s events in 120 s
        data[start : start + 1000] += rng.standard_normal((1000, 2)) * np.hanning(1000)[:, None]
    source = tmp_path / "road.npz"
    io.write(source, io.TimeHistory(data, fs, ["front", "rear"], ["m/s^2", "m/s^2"]))
    out = tmp_path / "edited" / "short.npz"
    assert cli.main(["edit", str(source), "--out", str(out), "--keep-damage", "0.9"]) == 0
    printed = capsys.readouterr().out
    assert "120.0 s ->" in printed and "front" in printed and "peak and valley kept" in printed
    short = io.read(out)
    listed = edit.Edit.read(tmp_path / "edited" / "short.edit.json")
    assert listed.keep_damage == 0.9 and listed.shortened > 0.5
    assert np.array_equal(short.data, listed.apply(data))  # anyone can redo the edit
    assert short.names == ("front", "rear") and short.fs == fs
    # A missing file, --out over the target and a bad share: one line each, exit 2.
    assert cli.main(["edit", str(tmp_path / "none.npz")]) == 2
    assert cli.main(["edit", str(source), "--out", str(source)]) == 2
    assert cli.main(["edit", str(source), "--keep-damage", "2"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 3 and all(line.startswith("dfid: error:") for line in err)
    assert "keep_damage" in err[2] and "target itself" in err[1]
