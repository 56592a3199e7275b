"""Nothing a session folder holds can corrupt it, run code, or reach outside it: a stale
resume keeps the runs another process recorded, a crafted manifest is refused, export
re-checks the limits, a full disk stops the campaign resumably, and every CLI failure is one
line."""

from __future__ import annotations

import errno
import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from dfid import cli
from dfid import config as configs
from dfid import session as sessions
from dfid.exceptions import SessionError
from dfid.session import Session

BASE = """
[rig]
bench = "linear"

[target]
service = true

[model]
taps = 200
seconds = 6.0

[run]
iterations = {iterations}
"""

SLOW_RIG = """
import time

from dfid import benches


def make(connect=0.0):
    time.sleep(connect)  # a rig that takes a while to connect
    return benches.linear()
"""


def campaign(tmp_path: Path, iterations: int, text: str = BASE) -> Path:
    path = tmp_path / "camp.toml"
    path.write_text(text.format(iterations=iterations))
    assert cli.main(["replicate", str(path), "-q"]) == 0
    return tmp_path / "camp-session"


def edit_manifest(folder: Path, change) -> None:
    manifest = json.loads((folder / "manifest.json").read_text())
    change(manifest)
    (folder / "manifest.json").write_text(json.dumps(manifest))


def test_a_stale_session_object_keeps_what_another_resume_recorded(tmp_path):
    folder = campaign(tmp_path, 3)
    stale = Session.open(folder)  # read before the other process goes on
    assert cli.main(["resume", str(folder), "-q", "--iterations", "6"]) == 0
    config = configs.load(tmp_path / "camp.toml")
    rig = config.rig()
    method = config.method(stale.model())
    sessions.run(stale, rig, method, iterations=7)
    done = Session.open(folder)
    assert len(done.runs) == 7  # runs 3-5 replayed, not deleted and redone
    assert all((folder / r["file"]).is_file() for r in done.runs)


def test_two_resumes_at_once_lose_nothing(tmp_path):
    (tmp_path / "slowrig.py").write_text(SLOW_RIG)
    text = BASE.replace('bench = "linear"', 'factory = "slowrig:make"')
    text = (
        text.replace("[model]\n", '[model]\ndrive = "drive.npz"\n')
        .replace("[target]\nservice = true", '[target]\nfile = "target.npz"')
        .replace("seconds = 6.0\n", "")
    )
    from dfid import benches, io

    rig = benches.linear()
    drive = benches.spring_identification_drive(6.0)
    io.write(tmp_path / "drive.npz", io.TimeHistory(drive, rig.fs))
    io.write(tmp_path / "target.npz", io.TimeHistory(benches.service_target(rig), rig.fs))
    folder = campaign(tmp_path, 3, text)
    before = [r["sha256"] for r in Session.open(folder).runs]
    edit_manifest(folder, lambda m: m["config"]["rig"].update(options={"connect": 2.0}))
    resume = [
        sys.executable,
        "-m",
        "dfid",
        "resume",
        str(folder),
        "-q",
        "--iterations",
        "8",
        "--allow-factory",
    ]
    first = subprocess.Popen(resume, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(0.5)
    second = subprocess.Popen(resume, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    outs = [p.communicate(timeout=240) for p in (first, second)]
    codes = [first.returncode, second.returncode]
    after = Session.open(folder)
    assert [r["sha256"] for r in after.runs][:3] == before  # the recorded runs are intact
    assert len(after.runs) == 8, (codes, outs)
    for code, (_, err) in zip(codes, outs, strict=True):
        assert code == 0 or "another process is running the session" in err, err


def test_a_session_naming_code_does_not_run_it_on_resume(tmp_path):
    folder = campaign(tmp_path, 2)
    marker = tmp_path / "MARKER"
    edit_manifest(
        folder,
        lambda m: m["config"].update(
            rig={"factory": "os:system", "options": {"command": f"echo pwned > {marker}"}}
        ),
    )
    assert cli.main(["resume", str(folder), "-q", "--iterations", "3"]) == 2
    assert not marker.exists()
    assert cli.main(["report", str(folder)]) == 0 and not marker.exists()
    assert cli.main(["export", str(folder)]) == 0 and not marker.exists()


def test_manifest_paths_cannot_leave_the_folder(tmp_path, capsys):
    folder = campaign(tmp_path, 2)
    outside = tmp_path / "outside.npz"
    np.savez(outside, drive=np.zeros((3, 1)), response=np.zeros((3, 1)))
    digest = sessions._sha256(outside)
    edit_manifest(folder, lambda m: m["runs"][1].update(file="../outside.npz", sha256=digest))
    with pytest.raises(SessionError, match="outside the session"):
        Session.open(folder)
    capsys.readouterr()
    assert cli.main(["export", str(folder)]) == 2
    assert "outside the session" in capsys.readouterr().err


def test_a_symlinked_runs_folder_is_refused_and_its_target_untouched(tmp_path):
    folder = campaign(tmp_path, 2)
    elsewhere = tmp_path / "elsewhere"
    (folder / "runs").rename(elsewhere)
    (folder / "runs").symlink_to(elsewhere)
    (elsewhere / "run-0099.npz").write_bytes(b"not listed: the clean-up would delete it")
    with pytest.raises(SessionError, match="symbolic link"):
        Session.open(folder)
    assert (elsewhere / "run-0099.npz").exists()


def test_export_rechecks_the_limits(tmp_path, capsys):
    folder = campaign(tmp_path, 3)
    best = Session.open(folder).drive().data
    edit_manifest(folder, lambda m: m["config"].update(limits={"max": float(best.max() / 2)}))
    capsys.readouterr()
    assert cli.main(["export", str(folder)]) == 2
    err = capsys.readouterr().err
    assert "breaks the session's drive limits and was not exported" in err
    assert not (folder / "drive.drv").exists()


def test_a_full_disk_stops_the_campaign_resumably(tmp_path, capsys, monkeypatch):
    folder = campaign(tmp_path, 2)
    real = sessions.atomic_write

    def full(path, payload):
        if Path(path).name.startswith("run-"):
            raise OSError(errno.ENOSPC, "No space left on device")
        return real(path, payload)

    monkeypatch.setattr(sessions, "atomic_write", full)
    capsys.readouterr()
    assert cli.main(["resume", str(folder), "-q", "--iterations", "4"]) == 2
    err = capsys.readouterr().err
    assert err.endswith("dfid: error: [Errno 28] No space left on device\n")
    assert "Traceback" not in err
    session = Session.open(folder)
    assert session.manifest["status"] == "stopped" and len(session.runs) == 2
    monkeypatch.setattr(sessions, "atomic_write", real)
    assert cli.main(["resume", str(folder), "-q", "--iterations", "4"]) == 0
    assert len(Session.open(folder).runs) == 4


def test_an_unexpected_failure_is_one_line(tmp_path, capsys, monkeypatch):
    folder = campaign(tmp_path, 2)
    from dfid import report

    def broken(*args, **kwargs):
        raise RuntimeError("something no one expected")

    monkeypatch.setattr(report, "write", broken)
    capsys.readouterr()
    assert cli.main(["report", str(folder)]) == 1
    err = capsys.readouterr().err
    assert err.startswith("dfid: error: RuntimeError: something no one expected")
    assert err.count("\n") == 1
