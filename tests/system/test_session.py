"""Sessions lose nothing: atomic files, verified manifests, exact resumption, and SIGKILL at
random moments."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import dfid
from dfid import campaign
from dfid.campaign import Session, build
from dfid.campaign.session import store

CONFIG = """
[rig]
bench = "mild_cubic"
snr_db = 40.0
seed = 5

[target]
service = true

[model]
identify = "lstsq"
taps = 400
seconds = 10.0
ridge = 1e-9                    # with "auto" PT may reach the noise floor and stop early

[method]
name = "pt"
band = "whole"                  # the thesis's step: it runs the whole budget at this noise

[run]
iterations = {iterations}
"""


def write_config(folder: Path, iterations: int) -> Path:
    path = folder / "campaign.toml"
    path.write_text(CONFIG.format(iterations=iterations))
    return path


def start(path: Path, folder: Path):
    config = campaign.load(path)
    session, built = campaign.start(config, folder, path.read_text())
    return session, config, built.rig


def go_on(session, config, rig, iterations):
    limits = build.limits(config, rig)
    return campaign.run(
        session, rig, build.method(config, session.model()), iterations=iterations, limits=limits
    )


def test_a_session_holds_every_run_and_verifies_it(tmp_path):
    cfg = write_config(tmp_path, 6)
    session, config, rig = start(cfg, tmp_path / "s")
    result = go_on(session, config, rig, 6)
    again = Session.open(tmp_path / "s")
    assert len(again.runs) == result.runs == 6
    assert again.manifest["status"] == "finished"
    assert (tmp_path / "s" / "config.toml").read_text() == cfg.read_text()
    last = again.load_run(again.best_run())
    assert np.array_equal(last["drive"], result.drive)
    assert np.array_equal(last["error"], again.target().data - last["response"])
    with np.load(tmp_path / "s" / again.runs[0]["file"]) as z:
        assert sorted(z.files) == ["drive", "response"]  # the error is derived, not stored
    nee = [r["metrics"]["nee_db"][0] for r in again.runs]
    assert nee == pytest.approx(result.nee_db[:, 0])
    # A damaged run file is caught on opening.
    f = tmp_path / "s" / again.runs[3]["file"]
    raw = bytearray(f.read_bytes())
    raw[-5] ^= 0xFF
    f.write_bytes(bytes(raw))
    with pytest.raises(dfid.SessionError, match="checksum"):
        Session.open(tmp_path / "s")
    with pytest.raises(dfid.SessionError, match="no session"):
        Session.open(tmp_path)
    with pytest.raises(dfid.SessionError, match="already holds"):
        start(cfg, tmp_path / "s")


@pytest.mark.slow
def test_the_target_is_scored_once_alongside_the_methods_start(tmp_path, monkeypatch):
    built = []
    original = store.TargetMetrics

    def counting(*args, **kwargs):
        built.append(dfid.threads.cores())
        return original(*args, **kwargs)

    monkeypatch.setattr(store, "TargetMetrics", counting)
    session, config, rig = start(write_config(tmp_path, 3), tmp_path / "s")
    result = go_on(session, config, rig, 3)
    assert result.runs == 3 and len(built) == 1
    if dfid.threads.cores() > 1:
        assert built == [max(1, dfid.threads.cores() // 2)]  # it shared the cores with start
    # The method seen through the session behaves as the one given.
    assert result.history and all("mu" in h for h in result.history)


def test_resuming_reaches_the_same_drive_as_an_uninterrupted_run(tmp_path):
    cfg = write_config(tmp_path, 12)
    whole, config, rig = start(cfg, tmp_path / "whole")
    reference = go_on(whole, config, rig, 12)

    part, config, rig = start(cfg, tmp_path / "part")
    go_on(part, config, rig, 5)
    # A new process: everything made afresh from the configuration and the folder.
    reopened = Session.open(tmp_path / "part")
    fresh = campaign.parse(reopened.manifest["config"], "<config>", reopened.manifest["config_dir"])
    resumed = go_on(reopened, fresh, build.rig(fresh), 12)
    assert np.array_equal(resumed.drive, reference.drive)
    for i in range(12):
        a, b = reopened.load_run(i), whole.load_run(i)
        assert all(np.array_equal(a[k], b[k]) for k in a)


def test_a_changed_method_cannot_resume_silently(tmp_path):
    cfg = write_config(tmp_path, 4)
    session, config, rig = start(cfg, tmp_path / "s")
    go_on(session, config, rig, 4)
    reopened = Session.open(tmp_path / "s")
    other = dfid.PTFxLMS(reopened.model(), safety=0.25)
    with pytest.raises(dfid.SessionError, match="another drive"):
        campaign.run(reopened, build.rig(config), other, iterations=6)


def test_leftovers_of_a_crash_are_cleared(tmp_path):
    cfg = write_config(tmp_path, 3)
    session, config, rig = start(cfg, tmp_path / "s")
    go_on(session, config, rig, 3)
    runs = tmp_path / "s" / "runs"
    (runs / ".run-0003.npz.abc.tmp").write_bytes(b"half")
    (runs / "run-0003.npz").write_bytes((runs / "run-0002.npz").read_bytes())  # never listed
    reader = Session.open(tmp_path / "s")  # reading deletes nothing
    assert len(list(runs.iterdir())) == 5
    with reader.writing():
        names = sorted(p.name for p in runs.iterdir())
        assert names == ["run-0000.npz", "run-0001.npz", "run-0002.npz"]
        with pytest.raises(dfid.SessionError, match="another process"):
            with Session.open(tmp_path / "s").writing():
                pass


def _check_intact(folder: Path) -> int:
    """Every file of the session is complete and readable; returns the completed runs."""
    if not (folder / "manifest.json").exists():
        return 0
    session = Session.open(folder)  # verifies every checksum
    with session.writing():  # what resuming does first: clear the dead writer's leftovers
        pass
    for i in range(len(session.runs)):
        run = session.load_run(i)
        assert run["drive"].shape[0] == run["response"].shape[0]
    for f in folder.rglob("*"):
        assert not f.name.endswith(".tmp")
        if f.suffix == ".npz":
            with np.load(f, allow_pickle=False) as z:
                z.files  # noqa: B018 - opening reads the zip directory
    json.loads((folder / "manifest.json").read_text())
    return len(session.runs)


@pytest.mark.slow
def test_sigkill_at_random_moments_loses_nothing(tmp_path):
    iterations = 90
    cfg = write_config(tmp_path, iterations)
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    cli = [sys.executable, "-m", "dfid"]
    ref = tmp_path / "reference"
    subprocess.run([*cli, "replicate", str(cfg), "--session", str(ref), "-q"], check=True, env=env)
    killed = tmp_path / "killed"
    rng = np.random.default_rng(2026)
    progress = []
    for _ in range(8):
        if (killed / "manifest.json").exists():
            cmd = [*cli, "resume", str(killed), "-q"]
        else:
            cmd = [*cli, "replicate", str(cfg), "--session", str(killed), "-q"]
        proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        time.sleep(rng.uniform(0.5, 3.0))
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        progress.append(_check_intact(killed))
    cmd = [*cli, "resume", str(killed), "-q"]
    if not (killed / "manifest.json").exists():
        cmd = [*cli, "replicate", str(cfg), "--session", str(killed), "-q"]
    subprocess.run(cmd, check=True, env=env)
    done, reference = Session.open(killed), Session.open(ref)
    assert len(done.runs) == len(reference.runs) == iterations
    assert progress == sorted(progress)  # completed runs only ever accumulate
    for i in range(iterations):
        a, b = done.load_run(i), reference.load_run(i)
        assert all(np.array_equal(a[k], b[k]) for k in a), f"run {i} differs"
    assert np.array_equal(done.drive().data, reference.drive().data)


def test_a_session_run_takes_a_single_ramp_level_as_replicate_does(tmp_path):
    """``ramp=0.5`` is one level to ``dfid.replicate``; the session's run used to fail on it
    (it made a list of the number)."""
    from dfid import benches, ident
    from dfid.io import TimeHistory

    rig = benches.linear()
    drive = benches.spring_identification_drive(6.0)
    model = ident.lstsq(drive, rig.run(drive), 200, fs=rig.fs, ridge=1e-4)
    target = benches.lap_target(rig, 2)[:3000]
    session = Session.create(
        tmp_path / "s", rig=rig, target=TimeHistory(target, rig.fs), model=model
    )
    campaign.run(session, rig, dfid.NewtonILC(model), iterations=3, ramp=0.5)
    assert [r["level"] for r in Session.open(tmp_path / "s").runs] == [0.5, 0.5, 1.0]
