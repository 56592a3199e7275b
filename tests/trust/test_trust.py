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

from dfid import campaign as wing
from dfid import cli
from dfid.campaign import Session, build
from dfid.campaign.session import files, store
from dfid.exceptions import SessionError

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
    config = wing.load(tmp_path / "camp.toml")
    rig = build.rig(config)
    method = build.method(config, stale.model())
    wing.run(stale, rig, method, iterations=7)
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
    # The edited configuration no longer follows the schema (a lap target needs a bench):
    # every command refuses the session as damaged, and none runs what it names.
    for command in (["resume", str(folder), "-q", "--iterations", "3"], ["report", str(folder)]):
        assert cli.main(command) == 2
        assert not marker.exists()
    assert cli.main(["export", str(folder)]) == 2 and not marker.exists()


def test_manifest_paths_cannot_leave_the_folder(tmp_path, capsys):
    folder = campaign(tmp_path, 2)
    outside = tmp_path / "outside.npz"
    np.savez(outside, drive=np.zeros((3, 1)), response=np.zeros((3, 1)))
    digest = files.sha256(outside)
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
    real = store.atomic_write

    def full(path, payload):
        if Path(path).name.startswith("run-"):
            raise OSError(errno.ENOSPC, "No space left on device")
        return real(path, payload)

    monkeypatch.setattr(store, "atomic_write", full)
    capsys.readouterr()
    assert cli.main(["resume", str(folder), "-q", "--iterations", "4"]) == 2
    err = capsys.readouterr().err
    assert err.endswith("dfid: error: [Errno 28] No space left on device\n")
    assert "Traceback" not in err
    session = Session.open(folder)
    assert session.manifest["status"] == "stopped" and len(session.runs) == 2
    monkeypatch.setattr(store, "atomic_write", real)
    assert cli.main(["resume", str(folder), "-q", "--iterations", "4"]) == 0
    assert len(Session.open(folder).runs) == 4


def test_an_unexpected_failure_is_one_line(tmp_path, capsys, monkeypatch):
    folder = campaign(tmp_path, 2)
    from dfid.campaign import report

    def broken(*args, **kwargs):
        raise RuntimeError("something no one expected")

    monkeypatch.setattr(report, "write", broken)
    capsys.readouterr()
    assert cli.main(["report", str(folder)]) == 1
    err = capsys.readouterr().err
    assert err.startswith("dfid: error: RuntimeError: something no one expected")
    assert err.count("\n") == 1


def test_an_unlisted_target_or_model_is_never_read(tmp_path):
    folder = campaign(tmp_path, 2)
    secret = tmp_path / "secret.npz"
    np.savez(secret, taps=np.ones((1, 1, 4)), fs=1000.0)
    for name in ("model.npz", "target.npz"):
        (folder / name).unlink()
        (folder / name).symlink_to(secret)
        edit_manifest(folder, lambda m, name=name: m["files"].pop(name))
        with pytest.raises(SessionError, match=f"{name} is not listed"):
            getattr(Session.open(folder), name.removesuffix(".npz"))()


def test_a_symlinked_model_is_refused_even_when_listed(tmp_path):
    folder = campaign(tmp_path, 2)
    outside = tmp_path / "model.npz"
    (folder / "model.npz").rename(outside)
    (folder / "model.npz").symlink_to(outside)
    with pytest.raises(SessionError, match="symbolic link"):
        Session.open(folder)


def test_a_run_file_claiming_more_than_it_holds_is_a_session_error(tmp_path, capsys):
    """A header claiming 10¹⁰ samples, its SHA-256 updated: refused before anything is
    reserved (it was a MemoryError)."""
    folder = campaign(tmp_path, 2)
    run = folder / "runs" / "run-0001.npz"
    fake = tmp_path / "fake.npy"
    with fake.open("wb") as fh:
        np.lib.format.write_array_header_1_0(
            fh, {"descr": "<f8", "fortran_order": False, "shape": (10**10, 1)}
        )
        fh.write(b"\0" * 64)
    import zipfile

    with zipfile.ZipFile(run, "w") as z:
        z.write(fake, "drive.npy")
        z.write(fake, "response.npy")
    digest = files.sha256(run)
    edit_manifest(folder, lambda m: m["runs"][1].update(sha256=digest))
    with pytest.raises(SessionError, match="claims"):
        Session.open(folder).load_run(1)
    capsys.readouterr()
    assert cli.main(["export", str(folder)]) == 2
    assert "claims" in capsys.readouterr().err


def test_comparisons_name_only_folders_of_the_session(tmp_path):
    folder = campaign(tmp_path, 2)
    other = campaign(tmp_path / "other", 2) if (tmp_path / "other").mkdir() is None else None
    for name in ("../other/camp-session", str(other), ".."):
        edit_manifest(folder, lambda m, name=name: m.update(comparisons={"x": name}))
        with pytest.raises(SessionError, match="not a folder of the session"):
            Session.open(folder).comparisons()
    (folder / "linked").symlink_to(other)
    edit_manifest(folder, lambda m: m.update(comparisons={"x": "linked"}))
    with pytest.raises(SessionError, match="symbolic link"):
        Session.open(folder).comparisons()


def test_a_symlinked_lock_creates_nothing_where_it_points(tmp_path, capsys):
    folder = campaign(tmp_path, 2)
    target = tmp_path / "created-by-dfid"
    (folder / ".lock").unlink(missing_ok=True)
    (folder / ".lock").symlink_to(target)
    capsys.readouterr()
    assert cli.main(["resume", str(folder), "-q", "--iterations", "3"]) == 2
    assert "symbolic link" in capsys.readouterr().err
    assert not target.exists()


@pytest.mark.filterwarnings("ignore::dfid.replicate.ClipWarning")
def test_a_resume_that_waited_for_the_lock_plays_within_the_limits_set_meanwhile(tmp_path):
    """A resume read the session, another amended its [limits] and ran: the first must not
    play drives within the limits it read before the lock (it played 9.05 over 8.55)."""
    folder = campaign(tmp_path, 3)
    waiting = Session.open(folder)  # read before the other process amends
    config = wing.load(tmp_path / "camp.toml")
    # Runs 0-2 peak at 2.15 upwards; left alone, runs 3-7 reach 19 to 1312.
    peak = 3 * max(float(waiting.load_run(r)["drive"].max()) for r in range(3))
    tight = tmp_path / "tight.toml"
    tight.write_text(BASE.format(iterations=4) + f"[limits]\nmax = {peak}\n")
    assert cli.main(["resume", str(folder), "-q", "--config", str(tight)]) == 0
    with pytest.raises(SessionError, match="amended by another process"):
        wing.run(waiting, build.rig(config), build.method(config, waiting.model()), iterations=8)
    # Whatever limits a caller passes, the session's own hold.
    fresh = Session.open(folder)
    rig = build.rig(config)
    played: list[float] = []
    real = rig.run
    rig.run = lambda u: played.append(float(u.max())) or real(u)
    result = wing.run(fresh, rig, build.method(config, fresh.model()), iterations=8, limits=None)
    assert result.clipped and len(played) == 4 and max(played) <= peak


def test_export_refuses_a_run_file_changed_after_it_was_measured(tmp_path, capsys):
    """A run file multiplied by 100, its SHA-256 updated in the manifest, with no limits to
    catch it (it was exported, peak 789,720 instead of 7,897)."""
    folder = campaign(tmp_path, 3)
    best = Session.open(folder).exportable_run()
    name = folder / "runs" / f"run-{best:04d}.npz"
    for scaled in ("drive", "both"):
        with np.load(name) as z:
            run = {k: z[k] for k in z.files}
        original = {k: v.copy() for k, v in run.items()}
        run["drive"] = run["drive"] * 100
        if scaled == "both":
            run["response"] = run["response"] * 100
        np.savez(name, **run)
        digest = files.sha256(name)
        edit_manifest(folder, lambda m, d=digest: m["runs"][best].update(sha256=d))
        capsys.readouterr()
        assert cli.main(["export", str(folder)]) == 2
        assert "changed after it was measured" in capsys.readouterr().err
        assert not (folder / "drive.drv").exists()
        np.savez(name, **original)
        digest = files.sha256(name)
        edit_manifest(folder, lambda m, d=digest: m["runs"][best].update(sha256=d))
    assert cli.main(["export", str(folder)]) == 0


def test_export_refuses_a_run_that_did_not_replicate_unless_forced(tmp_path, capsys):
    from dfid import io

    folder = campaign(tmp_path, 2)
    session = Session.open(folder)
    assert session.verify_run(1) < -10  # a run that replicated: exported as it is
    # A target a hundred times beyond the actuator's ±20 kN: the best run stays near 0 dB.
    far = tmp_path / "far"
    far.mkdir()
    target = session.target()
    io.write(far / "target.npz", io.TimeHistory(100 * target.data, target.fs))
    text = BASE.replace("service = true", 'file = "target.npz"').format(iterations=2)
    (far / "camp.toml").write_text(text + "[limits]\nmin = -20000.0\nmax = 20000.0\n")
    assert cli.main(["replicate", str(far / "camp.toml"), "-q"]) == 0
    capsys.readouterr()
    assert cli.main(["export", str(far / "camp-session")]) == 2
    assert "did not replicate the target" in capsys.readouterr().err
    assert cli.main(["export", str(far / "camp-session"), "--force"]) == 0


def _set(path: tuple, value):
    def change(m):
        for key in path[:-1]:
            m = m[key]
        if value is KeyError:
            del m[path[-1]]
        else:
            m[path[-1]] = value

    return change


@pytest.mark.parametrize(
    "path,value,says",
    [
        (("fs",), "1000", "fs must be a positive number"),
        (("fs",), -1.0, "fs must be a positive number"),
        (("outputs",), KeyError, "outputs must hold"),
        (("outputs", "names"), ["y", "z"], "outputs must hold"),
        (("inputs", "units"), [1], "inputs must hold"),
        (("config",), [], "config must be a dict"),
        (("config", "limits"), [1, 2], r"its configuration: \[limits\]: must be a table"),
        (("config", "run", "iterations"), "many", r"\[run\] iterations"),
        (("status",), KeyError, "status is missing"),
        (("config_dir",), KeyError, "config_dir is missing"),
        (("files", "target.npz"), 5, "has no SHA-256"),
        (("rig_limits",), {"max": "x"}, "rig_limits"),
        (("runs", 1), "x", "run 1: not a record"),
        (("runs", 1, "run"), 7, "run 1: its number is 7"),
        (("runs", 0, "file"), KeyError, "run 0: no file"),
        (("runs", 1, "metrics"), {"nee_db": "low"}, "metrics.nee_db"),
        (("runs", 1, "metrics", "nee_db"), [1.0, 2.0], "metrics.nee_db must hold 1"),
        (("runs", 1, "level"), 0.0, "level must be in"),
        (("runs", 1, "accepted"), "yes", "accepted must be true or false"),
        (("runs", 1, "acceptance"), {"global_rms_db": None}, "acceptance must hold numbers"),
        (("amendments",), {"a": 1}, "amendments must be a list"),
        (("comparisons",), ["x"], "comparisons must be a dict"),
    ],
)
def test_a_manifest_edited_by_hand_is_refused_in_one_line(tmp_path, capsys, path, value, says):
    """A manifest with a key missing or of another type: report, export and resume refuse
    it as a damaged session, naming what is wrong, never 'unexpected'."""
    folder = campaign(tmp_path, 2)
    edit_manifest(folder, _set(path, value))
    with pytest.raises(SessionError, match=f"manifest.json is damaged: .*{says}"):
        Session.open(folder)
    for command in (["report", str(folder)], ["export", str(folder)], ["resume", str(folder)]):
        capsys.readouterr()
        assert cli.main([*command, "-q"] if command[0] == "resume" else command) == 2
        err = capsys.readouterr().err
        assert "manifest.json is damaged" in err and "unexpected" not in err, err
