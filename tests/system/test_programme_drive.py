"""A programme's event that starts from a drive iterated before: edited, the drive is cut by
the same edit and only the joins are iterated, the rest of it bit for bit."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from dfid import benches, cli, edit, io
from dfid.campaign import Session
from dfid.outcome import slice_mask

pytest.importorskip("dask.distributed")

CAMPAIGN = """
[rig]
bench = "linear"
[target]
file = "pave.npz"
[model]
taps = 300
[method]
name = "newton"
[run]
iterations = {iterations}
"""

PROGRAMME = """
[programme]
join = 0.2

[campaign.rig]
bench = "linear"
[campaign.model]
taps = 300
[campaign.method]
name = "newton"
[campaign.run]
iterations = 4

[events.pave]
target = "pave.npz"
keep_damage = 0.95
drive = "{drive}"

[[sequence]]
event = "pave"
repeats = 2
"""


def _pave(folder: Path) -> None:
    """30 s of road, loud in three 5 s stretches and quiet between, for the edit to cut."""
    import scipy.signal

    rig = benches.linear()
    n = int(30 * rig.fs)
    sos = scipy.signal.butter(4, [1.0, 20.0], "bandpass", fs=rig.fs, output="sos")
    noise = scipy.signal.sosfiltfilt(sos, np.random.default_rng(3).standard_normal(n))
    loud = (np.arange(n) // int(5 * rig.fs)) % 2 == 1
    drive = 1000.0 * noise * np.where(loud, 1.0, 0.05) / noise.std()
    target = rig.run(drive[:, None])
    io.write(
        folder / "pave.npz", io.TimeHistory(target, rig.fs, rig.output_names, rig.output_units)
    )


@pytest.fixture(scope="module")
def iterated(tmp_path_factory):
    """The pave road's drive iterated whole (4 runs), as a lab has it before the edit."""
    folder = tmp_path_factory.mktemp("joins")
    _pave(folder)
    (folder / "full.toml").write_text(CAMPAIGN.format(iterations=4))
    assert cli.main(["replicate", str(folder / "full.toml"), "-q"]) == 0
    full = Session.open(folder / "full-session")
    best = full.best_run()
    io.write(folder / "pave.drive.npz", full.drive(best))
    (folder / "week.toml").write_text(PROGRAMME.format(drive="pave.drive.npz"))
    out = folder / "week"
    args = ["programme", str(folder / "week.toml"), "--out", str(out), "-q", "--workers", "1"]
    assert cli.main(args) == 0
    return folder, out, full, best


def test_the_edited_events_drive_is_the_iterated_one_cut_and_only_its_joins_change(iterated):
    folder, out, full, best = iterated
    record = json.loads((out / "programme.json").read_text())
    session = Session.open(out / record["events"]["pave"]["session"])
    cut = edit.Edit.read(out / "targets" / "pave.edit.json")
    assert 0 < cut.shortened < 1
    drive = io.read(folder / "pave.drive.npz").data
    started = cut.apply(drive)
    # Run 0 plays the iterated drive cut by the same edit, kept in the session.
    np.testing.assert_array_equal(session.initial_drive(), started)
    np.testing.assert_array_equal(session.load_run(0)["drive"], started)
    # Only the joins adapt, each ± twice the model's length (300 taps at 1 kHz: 0.6 s).
    slices = cut.slices(edit.join_margin(300, 1000.0))
    assert edit.join_margin(300, 1000.0) == pytest.approx(0.6)
    assert [list(s) for s in slices] == session.manifest["config"]["run"]["slices"]
    mask = slice_mask(slices, cut.length, 1000.0)
    assert 0 < mask.mean() < 1
    last = session.load_run(len(session.runs) - 1)["drive"]
    np.testing.assert_array_equal(last[~mask], started[~mask])
    assert not np.array_equal(last[mask], started[mask])
    # The cut drive starts far below the zero drive's 0 dB (its joins are what is off), and
    # as many updates of the joins alone as the full campaign made bring it within 1 dB of
    # that campaign's NEE (measured: -33.0, then -40.2 against -40.2; with 0.1 s joins it
    # started at -15.4).
    worst = [max(r["metrics"]["nee_db"]) for r in session.runs]
    whole = max(full.runs[best]["metrics"]["nee_db"])
    assert worst[0] < -10
    assert len(session.runs) == len(full.runs) and min(worst) <= whole + 1.0
    assert min(worst) < worst[0] - 5


def test_an_events_drive_of_another_length_is_one_line(iterated, tmp_path, capsys):
    folder, _, _, _ = iterated
    short = io.read(folder / "pave.drive.npz")
    io.write(tmp_path / "short.npz", io.TimeHistory(short.data[:-10], short.fs))
    (tmp_path / "pave.npz").write_bytes((folder / "pave.npz").read_bytes())
    (tmp_path / "p.toml").write_text(PROGRAMME.format(drive="short.npz"))
    assert cli.main(["programme", str(tmp_path / "p.toml"), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert "[events.pave] drive: has" in err and "the drive iterated for that target" in err


def test_an_events_missing_drive_file_is_one_line(iterated, tmp_path, capsys):
    folder, _, _, _ = iterated
    (tmp_path / "pave.npz").write_bytes((folder / "pave.npz").read_bytes())
    (tmp_path / "p.toml").write_text(PROGRAMME.format(drive="nowhere.npz"))
    assert cli.main(["programme", str(tmp_path / "p.toml"), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "[events.pave] drive:" in err
    assert not (tmp_path / "o").exists()


def test_an_event_the_edit_cannot_cut_starts_from_its_drive_whole(iterated, tmp_path, capsys):
    folder, _, _, _ = iterated
    for name in ("pave.npz", "pave.drive.npz"):
        (tmp_path / name).write_bytes((folder / name).read_bytes())
    text = PROGRAMME.format(drive="pave.drive.npz").replace(
        "keep_damage = 0.95", "keep_damage = 1.0"
    )
    (tmp_path / "p.toml").write_text(text)
    out = tmp_path / "o"
    assert (
        cli.main(["programme", str(tmp_path / "p.toml"), "--out", str(out), "--workers", "1"]) == 0
    )
    said = capsys.readouterr()
    assert "the record is kept whole" in said.err
    assert "nothing to join: its drive iterated whole" in said.out + said.err
    record = json.loads((out / "programme.json").read_text())
    session = Session.open(out / record["events"]["pave"]["session"])
    assert edit.Edit.read(out / "targets" / "pave.edit.json").joins == ()
    assert session.manifest["config"]["run"].get("slices") is None
    drive = io.read(folder / "pave.drive.npz").data
    np.testing.assert_array_equal(session.load_run(0)["drive"], drive)
