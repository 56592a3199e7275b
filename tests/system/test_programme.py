"""Durability programmes: events iterated as sessions, a schedule written, played and
resumed after kills."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from dfid import benches, cli, edit, io
from dfid.campaign import Session, drive_file, play, schedule
from dfid.exceptions import SessionError
from dfid.metrics import damage_in_time

pytest.importorskip("dask.distributed")


def _events(folder: Path) -> None:
    """Two event targets on the linear bench (exact drives exist), one with quiet stretches
    for the edit to cut."""
    rig = benches.linear()
    for name, seed in (("pave", 1), ("kerb", 2)):
        target = benches.lap_target(rig, seed)
        if name == "pave":  # loud in its middle third only
            n = target.shape[0]
            target = (
                target
                * np.r_[np.full(n // 3, 0.05), np.ones(n - 2 * (n // 3)), np.full(n // 3, 0.05)][
                    :, None
                ]
            )
        io.write(
            folder / f"{name}.npz",
            io.TimeHistory(target, rig.fs, rig.output_names, rig.output_units),
        )


PROGRAMME = """
[programme]
name = "test week"
join = 0.2
layout = "{layout}"
reference = "kerb.npz"
reference_repeats = 4

[campaign.rig]
bench = "linear"
[campaign.method]
name = "newton"
[campaign.run]
iterations = 3

[events.pave]
target = "pave.npz"
keep_damage = 0.95
edit_join = 0.3
[events.kerb]
target = "kerb.npz"
campaign = {{ "run.iterations" = 2 }}

[[sequence]]
event = "pave"
repeats = {pave}
[[sequence]]
event = "kerb"
repeats = {kerb}
level = 0.8
pause = 0.01
"""


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    folder = tmp_path_factory.mktemp("programme")
    _events(folder)
    (folder / "week.toml").write_text(PROGRAMME.format(pave=3, kerb=2, layout="one"))
    out = folder / "week"
    assert (
        cli.main(
            ["programme", str(folder / "week.toml"), "--out", str(out), "-q", "--workers", "1"]
        )
        == 0
    )
    return folder, out


def test_a_programme_iterates_each_event_once_and_writes_its_drives_and_schedule(built):
    folder, out = built
    record = json.loads((out / "programme.json").read_text())
    assert set(record["events"]) == {"pave", "kerb"}
    assert record["passes"] == [
        ["pave", 0, 1.0, 0.0],
        ["pave", 1, 1.0, 0.0],
        ["pave", 2, 1.0, 0.0],
        ["kerb", 0, 0.8, 0.01],
        ["kerb", 1, 0.8, 0.01],
    ]
    # The edited event's target is the cut one, with its edit list beside it.
    assert (out / "targets" / "pave.edit.json").exists()
    edited = io.read(out / "targets" / "pave.npz").data
    original = io.read(folder / "pave.npz").data
    assert edited.shape[0] < 0.8 * original.shape[0]
    joins = edit.Edit.read(out / "targets" / "pave.edit.json").joins  # edit_join's, or doubled
    assert joins and {j // 300 for j in joins} <= {1, 2, 4, 8} and min(joins) == 300
    for event in record["events"].values():
        drive = io.read(out / event["rpc3"])  # RPC III, as a controller takes it
        assert drive.data.shape == (event["samples"], 1) and drive.names == ("F",)
        exact = io.read(out / event["drive"]).data  # what play plays: the session's drive
        session = Session.open(out / event["session"])
        assert np.array_equal(exact, session.drive(event["run"]).data)
        assert np.abs(drive.data - exact).max() <= np.abs(exact).max() / 32000
    # Each event's campaign is its own: the kerb's ran 2 runs, the pave's 3.
    runs = {
        n: len(json.loads((out / e["session"] / "manifest.json").read_text())["runs"])
        for n, e in record["events"].items()
    }
    assert runs == {"pave": 3, "kerb": 2}
    rows = (out / "sequence.csv").read_text().splitlines()
    assert rows[0] == "pass,event,repeat,level,pause_s,drive" and len(rows) == 6
    # layout = "one": the whole schedule as one drive, each pass as played, pauses at rest.
    whole = io.read(out / "drives" / "programme.drv").data
    parts = []
    for event, _, level, pause in record["passes"]:
        exact = io.read(out / record["events"][event]["drive"]).data
        parts += [
            schedule.pass_drive(exact, record["fs"], level, record["join"]),
            np.zeros((round(pause * record["fs"]), 1)),
        ]
    expected = np.concatenate(parts)
    assert whole.shape == expected.shape
    assert np.abs(whole - expected).max() <= np.abs(expected).max() / 32000  # 16-bit


def test_the_programmes_damage_is_rainflow_over_the_schedule_as_played(built):
    _, out = built
    record = json.loads((out / "programme.json").read_text())
    ms = record["exponents"]
    # The schedule's targets laid end to end, each pass scaled and tapered as played (the
    # pauses at rest): rainflow over the whole of it.
    pieces = []
    for event, _, level, pause in record["passes"]:
        target = io.read(record["events"][event]["target"]).data
        pieces.append(schedule.pass_drive(target, record["fs"], level, record["join"]))
        pieces.append(np.zeros((int(round(pause * record["fs"])), 1)))
    whole = np.concatenate(pieces)
    measured = damage_in_time(whole, whole.shape[0], ms)[0]
    np.testing.assert_allclose(record["damage"], measured, rtol=1e-9)
    # The reference road played its 4 repeats in a row, rainflow over all of them.
    kerb = io.read(out.parent / "kerb.npz").data
    four = np.concatenate([kerb] * 4)
    np.testing.assert_allclose(
        record["reference_damage"], damage_in_time(four, four.shape[0], ms)[0], rtol=1e-9
    )


def test_the_schedules_damage_counts_every_pass_without_laying_them_all_out():
    """Rows of 1, 2 and 7 passes alike, levels, pauses and two events whose means differ (so
    that cycles between events count): rainflow over the schedule laid out whole."""
    rng = np.random.default_rng(12)
    targets = {
        "a": rng.standard_normal((900, 2)).cumsum(axis=0) * 0.1,
        "b": 3.0 + rng.standard_normal((700, 2)),
    }
    passes = [("a", r, 1.0, 0.0) for r in range(7)]
    passes += [("b", 0, 0.8, 0.05), ("a", 0, 0.9, 0.0), ("a", 1, 0.9, 0.0)]
    passes += [("b", r, 1.0, 0.02) for r in range(3)] + [("b", 3, 1.0, 0.0)]
    fs, join = 100.0, 0.5
    whole = []
    for event, _, level, pause in passes:
        whole += [
            schedule.pass_drive(targets[event], fs, level, join),
            np.zeros((int(round(pause * fs)), 2)),
        ]
    laid = np.concatenate(whole)
    np.testing.assert_allclose(
        schedule.schedule_damage(passes, targets, fs, join),
        damage_in_time(laid, laid.shape[0], schedule.EXPONENTS)[0],
        rtol=1e-9,
    )


def test_play_records_every_pass_flags_a_changed_specimen_and_the_report_shows_it(built, tmp_path):
    import shutil

    _, source = built
    out = tmp_path / "week"
    shutil.copytree(source, out)
    waited = []
    rig = benches.linear()
    done = play.play(out, rig=rig, wait=waited.append)
    assert [e["pass"] for e in done] == list(range(5)) and waited == [0.01, 0.01]
    assert not any(e["flags"] for e in done)
    record = json.loads((out / "programme.json").read_text())
    assert all(e["sha256"] == record["events"][e["event"]]["sha256"] for e in done)
    # Played again: nothing is left to play.
    assert len(play.play(out, rig=rig, wait=waited.append)) == 5 and len(waited) == 2
    # A specimen that softened: the same drives on a rig 30 % more compliant.
    (out / "play" / "passes.jsonl").write_text("".join(json.dumps(e) + "\n" for e in done[:1]))

    class Softer:
        def __init__(self, rig):
            self.rig, self.fs = rig, rig.fs
            self.n_inputs, self.n_outputs = rig.n_inputs, rig.n_outputs

        def run(self, drive):
            return 1.3 * self.rig.run(drive)

    told = []
    again = play.play(out, rig=Softer(rig), wait=lambda s: None, say=told.append)
    assert again[1]["flags"] and "y RMS +30%" in again[1]["flags"][0]
    report = play.report(out).read_text()
    assert "5 of 5 passes played" in report and "y RMS +30%" in report
    assert "## Damage" in report and "of the road" in report


def test_a_changed_drive_file_and_a_second_player_are_refused(built, tmp_path):
    import shutil

    from dfid.campaign.session.files import open_lock, try_lock

    _, source = built
    out = tmp_path / "week"
    shutil.copytree(source, out)
    (out / "play").mkdir(exist_ok=True)
    fd = open_lock(out / "play" / ".lock")
    assert try_lock(fd)
    with pytest.raises(SessionError, match="another player"):
        play.play(out, rig=benches.linear())
    os.close(fd)
    drive = out / "drives" / "pave.drv"
    original = drive.read_bytes()
    data = bytearray(original)
    data[len(data) // 2] ^= 0xFF  # one byte of the drive's samples
    drive.write_bytes(bytes(data))
    with pytest.raises(SessionError, match="checksum"):
        play.play(out, rig=benches.linear())
    assert cli.main(["play", str(tmp_path / "nothing")]) == 2
    # A record folder that leads elsewhere is refused: play writes nothing outside.
    shutil.rmtree(out / "play")
    (tmp_path / "elsewhere").mkdir()
    (out / "play").symlink_to(tmp_path / "elsewhere")
    drive.write_bytes(original)
    with pytest.raises(SessionError, match="symbolic link"):
        play.play(out, rig=benches.linear())
    assert not any((tmp_path / "elsewhere").iterdir())


@pytest.mark.parametrize(
    "text, match",
    [
        (
            "[campaign.rig]\nbench = 'linear'\n[[sequence]]\nevent = 'x'\n",
            r"\[events\]: is missing",
        ),
        (PROGRAMME.format(pave=1, kerb=1, layout="long"), "layout"),
        (PROGRAMME.format(pave=0, kerb=1, layout="events"), "repeats must be"),
        (
            PROGRAMME.format(pave=1, kerb=1, layout="events").replace(
                'event = "kerb"', 'event = "curb"'
            ),
            "'curb' is not one of",
        ),
        (PROGRAMME.format(pave=1, kerb=1, layout="events") + "\n[other]\n", "unknown table"),
        (
            PROGRAMME.format(pave=1, kerb=1, layout="events").replace(
                "keep_damage = 0.95", "keep_damage = 1.5"
            ),
            "keep_damage",
        ),
        (
            PROGRAMME.format(pave=1, kerb=1, layout="events").replace(
                'target = "kerb.npz"', 'target = "kerb.npz"\nedit_join = 0.3'
            ),
            "edit_join: needs keep_damage",
        ),
        (
            PROGRAMME.format(pave=1, kerb=1, layout="events").replace(
                "edit_join = 0.3", "edit_join = -1"
            ),
            "edit_join",
        ),
    ],
)
def test_a_bad_programme_is_one_line(tmp_path, capsys, text, match):
    (tmp_path / "p.toml").write_text(text)
    assert cli.main(["programme", str(tmp_path / "p.toml"), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("dfid: error:")
    assert __import__("re").search(match, err)


def test_an_event_too_short_for_its_joins_is_one_line_before_any_campaign(tmp_path, capsys):
    _events(tmp_path)
    text = PROGRAMME.format(pave=1, kerb=1, layout="events")
    (tmp_path / "p.toml").write_text(text.replace("edit_join = 0.3", "edit_join = 100"))
    args = ["programme", str(tmp_path / "p.toml"), "--out", str(tmp_path / "o"), "-q"]
    assert cli.main(args) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("dfid: error: [events.pave]: ")
    assert "too short to edit with joins of 100 s" in err and "shorter join" in err
    assert not list(tmp_path.glob("o/**/manifest.json"))  # no campaign began


@pytest.mark.slow
def test_sigkill_at_random_moments_then_play_again_plays_exactly_the_rest(tmp_path):
    folder = tmp_path
    _events(folder)
    # 3000 passes of a few ms each: about 12 s of schedule, for the kills to land in.
    (folder / "week.toml").write_text(PROGRAMME.format(pave=1500, kerb=1500, layout="events"))
    out = folder / "week"
    assert (
        cli.main(
            ["programme", str(folder / "week.toml"), "--out", str(out), "-q", "--workers", "1"]
        )
        == 0
    )
    total = len(json.loads((out / "programme.json").read_text())["passes"])
    rng = np.random.default_rng(0)
    command = [sys.executable, "-m", "dfid", "play", str(out), "--no-pauses", "-q"]
    log = out / "play" / "passes.jsonl"

    def size() -> int:
        return log.stat().st_size if log.exists() else 0

    kills = 0
    while kills < 21:
        # A random point of the schedule, whatever the machine's speed: after 0-40 kB more of
        # the record, about 0-120 passes (0: while the interpreter is still starting).
        proc = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        goal = size() + int(rng.integers(0, 40_000))
        while proc.poll() is None and size() < goal:
            time.sleep(0.001)
        if proc.poll() is not None:  # it finished before the kill
            break
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        kills += 1
    final = subprocess.run(command, capture_output=True, text=True)
    assert final.returncode == 0, final.stderr
    done = play.played(out)
    assert kills >= 20, f"only {kills} kills landed before the schedule ended"
    assert [e["pass"] for e in done] == list(range(total))  # none lost, none doubled
    record = json.loads((out / "programme.json").read_text())
    assert [[e["event"], e["repeat"]] for e in done] == [p[:2] for p in record["passes"]]
    assert len(done.cut_off) >= 1  # some kills landed mid-pass, and those were played again


def test_a_drive_at_its_rate_limit_is_written_as_rpc3_within_it(tmp_path):
    from dfid import DriveLimits

    limits = DriveLimits(min=-0.1, max=0.1, max_rate=2.0)
    rng = np.random.default_rng(3)
    drive = limits.clip(np.cumsum(rng.standard_normal((20_000, 2)), axis=0) * 0.01, 1000.0)
    assert np.isclose(np.abs(np.diff(drive, axis=0)).max() * 1000.0, 2.0)  # at the limit
    path = tmp_path / "d.drv"
    drive_file.write_rpc3_within(path, io.TimeHistory(drive, 1000.0), [limits])
    written = io.read(path).data
    assert not limits.violations(written, 1000.0)
    assert np.abs(written - drive).max() <= 1e-4 * np.abs(drive).max()
