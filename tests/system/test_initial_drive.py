"""``[run] drive``: a campaign that starts from a drive file instead of zeros, kept in the
session so that resuming replays it bit for bit, and checked before anything plays."""

from __future__ import annotations

import numpy as np
import pytest
from campaigns import LINEAR as BASE

from dfid import DriveLimitError, cli, io
from dfid.campaign import ConfigError, Session, load, start
from dfid.exceptions import SessionError
from dfid.rig import SimulatedRig


def _first_campaign(tmp_path) -> np.ndarray:
    """The drive a 3-run campaign left (the one to start the next from)."""
    path = tmp_path / "first.toml"
    path.write_text(BASE.format(iterations=3))
    assert cli.main(["replicate", str(path), "-q"]) == 0
    return Session.open(tmp_path / "first-session").load_run(2)["drive"]


def _write_drive(path, drive: np.ndarray, fs: float = 1000.0, units=("N",)) -> None:
    io.write(path, io.TimeHistory(drive, fs, ["F"] * drive.shape[1], list(units)))


def _spy_runs(monkeypatch) -> list[np.ndarray]:
    played: list[np.ndarray] = []
    run = SimulatedRig.run

    def spy(self, drive):
        played.append(np.array(drive))
        return run(self, drive)

    monkeypatch.setattr(SimulatedRig, "run", spy)
    return played


def test_run_0_plays_the_drive_file_and_a_resumed_session_replays_it_without_the_file(tmp_path):
    drive = _first_campaign(tmp_path)
    _write_drive(tmp_path / "start.npz", drive)
    text = BASE.format(iterations=4) + 'drive = "start.npz"\n'
    whole = tmp_path / "whole.toml"
    whole.write_text(text)
    assert cli.main(["replicate", str(whole), "-q"]) == 0
    straight = Session.open(tmp_path / "whole-session")
    np.testing.assert_array_equal(straight.load_run(0)["drive"], drive)
    np.testing.assert_array_equal(straight.initial_drive(), drive)
    first = Session.open(tmp_path / "first-session")

    # Run 0 starts where the first campaign's run 2 stood, not at the zero drive's error.
    def worst(session, run):
        return max(session.runs[run]["metrics"]["nee_db"])

    assert worst(straight, 0) == pytest.approx(worst(first, 2))
    assert worst(straight, 0) < worst(first, 0) - 20
    parts = tmp_path / "parts.toml"
    parts.write_text(text)
    assert cli.main(["replicate", str(parts), "-q", "--iterations", "2"]) == 0
    (tmp_path / "start.npz").unlink()  # the session keeps its own copy
    assert cli.main(["resume", str(tmp_path / "parts-session"), "-q", "--iterations", "4"]) == 0
    resumed = Session.open(tmp_path / "parts-session")
    assert len(resumed.runs) == len(straight.runs) == 4
    for a, b in zip(straight.runs, resumed.runs, strict=True):
        np.testing.assert_array_equal(
            straight.load_run(a["run"])["drive"], resumed.load_run(b["run"])["drive"]
        )


def test_a_session_without_a_drive_file_has_no_initial_drive(tmp_path):
    _first_campaign(tmp_path)
    session = Session.open(tmp_path / "first-session")
    assert session.initial_drive() is None
    assert not (tmp_path / "first-session" / "initial_drive.npz").exists()


@pytest.mark.parametrize(
    ("make", "match"),
    [
        (lambda d: (np.hstack([d, d]), 1000.0, ("N", "N")), "has 2 channels but the rig has 1"),
        (lambda d: (d[:-1], 1000.0, ("N",)), "has 24999 samples, the target 25000"),
        (lambda d: (d, 500.0, ("N",)), "sampled at 500 Hz, the rig at 1000"),
        (lambda d: (d, 1000.0, ("kN",)), "in 'kN', the rig's input in 'N'"),
    ],
)
def test_a_drive_file_that_does_not_fit_is_refused_before_anything_plays(
    tmp_path, monkeypatch, make, match
):
    data, fs, units = make(np.full((25000, 1), 10.0))
    _write_drive(tmp_path / "start.npz", data, fs, units)
    path = tmp_path / "c.toml"
    path.write_text(BASE.format(iterations=2) + 'drive = "start.npz"\n')
    played = _spy_runs(monkeypatch)
    with pytest.raises(ConfigError, match=r"\[run\] drive: .*" + match):
        start(load(path), tmp_path / "s")
    assert played and 6000 not in [len(d) for d in played]  # the target's, no identification
    assert not (tmp_path / "s").exists()


def test_a_missing_drive_file_names_the_key(tmp_path):
    path = tmp_path / "c.toml"
    path.write_text(BASE.format(iterations=2) + 'drive = "nowhere.npz"\n')
    with pytest.raises(ConfigError, match=r"\[run\] drive"):
        start(load(path), tmp_path / "s")


def test_a_drive_file_over_the_limits_never_reaches_the_rig(tmp_path, monkeypatch):
    drive = np.zeros((25000, 1))
    drive[3000] = 5e4
    _write_drive(tmp_path / "start.npz", drive)
    path = tmp_path / "c.toml"
    path.write_text(
        BASE.format(iterations=2)
        + 'drive = "start.npz"\n[limits]\nmin = -4e4\nmax = 4e4\nclip = true\n'
    )
    played = _spy_runs(monkeypatch)
    with pytest.raises(DriveLimitError, match=r"\[run\] drive start.npz exceeds \[limits\]"):
        start(load(path), tmp_path / "s")
    assert not any(np.abs(d).max() > 4e4 for d in played)
    assert not (tmp_path / "s").exists()


def test_resume_refuses_another_initial_drive(tmp_path, capsys):
    drive = _first_campaign(tmp_path)
    _write_drive(tmp_path / "start.npz", drive)
    _write_drive(tmp_path / "other.npz", 0.5 * drive)
    path = tmp_path / "c.toml"
    path.write_text(BASE.format(iterations=2) + 'drive = "start.npz"\n')
    assert cli.main(["replicate", str(path), "-q"]) == 0
    other = tmp_path / "other.toml"
    other.write_text(BASE.format(iterations=3) + 'drive = "other.npz"\n')
    capsys.readouterr()
    assert cli.main(["resume", str(tmp_path / "c-session"), "--config", str(other)]) == 2
    err = capsys.readouterr().err
    assert "[run] drive: differs from the session's" in err and "Traceback" not in err
    assert len(Session.open(tmp_path / "c-session").runs) == 2


def test_run_0_of_a_given_drive_is_exportable_and_of_zeros_is_not(tmp_path):
    drive = _first_campaign(tmp_path)
    zero = tmp_path / "zero.toml"
    zero.write_text(BASE.format(iterations=1))
    assert cli.main(["replicate", str(zero), "-q"]) == 0
    with pytest.raises(SessionError, match=r"no accepted run after run 0 \(the zero drive\)"):
        Session.open(tmp_path / "zero-session").exportable_run()
    _write_drive(tmp_path / "start.npz", drive)
    given = tmp_path / "given.toml"
    given.write_text(BASE.format(iterations=1) + 'drive = "start.npz"\n')
    assert cli.main(["replicate", str(given), "-q"]) == 0
    session = Session.open(tmp_path / "given-session")
    assert session.exportable_run() == 0
    np.testing.assert_array_equal(session.drive(0).data, drive)
