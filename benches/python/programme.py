"""A durability programme at a lab's size: 20 road events x 50 repeats on the 7-post car.

One identification (the bench's own drive), a model file every event's campaign shares, 20
road events drawn as the acceptance matrix draws 7-post roads (two adjacent ISO 8608
classes, speeds within 5-40 m/s, track coherence 0.1-0.9), each iterated by Newton ILC as
a session (`dfid programme`, two local workers), then the schedule: each event repeated,
at levels 1, 0.9 and 0.8 in turn, with a pause after every fifth event. Then every pass
played on the car (`dfid.campaign.play`, pauses skipped).

Printed: the time of each step; the event campaigns' worst-channel NEE (median / worst);
the programme's damage table (`schedule_damage`: a row's first two passes laid out, the
rest as repeated) against rainflow over the whole schedule laid out as played (each pass
tapered and scaled, the pauses at rest), per channel and Basquin exponent 3-8: its worst
relative difference; and the sum over the passes of each one's damage as repeated against
the table (what the cycles between events add);
whether every join and pass of the laid-out drive is within the rig's limits; and what the
player recorded.

    python benches/python/programme.py [--events 20] [--repeats 50] [--seconds 10]
        [--runs 5] [--out DIR] [--quick]
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--events", type=int, default=20)
    parser.add_argument("--repeats", type=int, default=50)
    parser.add_argument("--seconds", type=float, default=10.0, help="each event's length (s)")
    parser.add_argument("--runs", type=int, default=10, help="Newton updates per event")
    parser.add_argument("--identify", type=float, default=120.0, help="s of identification")
    parser.add_argument("--out", type=Path, help="keep the programme here")
    parser.add_argument("--quick", action="store_true", help="3 events x 4 repeats of 5 s (CI)")
    args = parser.parse_args()
    if args.quick:
        args.events, args.repeats, args.seconds, args.runs, args.identify = 3, 4, 5.0, 3, 30.0
    with tempfile.TemporaryDirectory() as tmp:
        folder = args.out or Path(tmp)
        folder.mkdir(parents=True, exist_ok=True)
        run(folder, args)


def run(folder: Path, args: argparse.Namespace) -> None:
    from threadpoolctl import threadpool_limits

    from dfid import benches, cli, ident, io
    from dfid import seven_post as car
    from dfid.campaign import play, schedule
    from dfid.campaign.session import Session
    from dfid.metrics import damage_in_time

    rig = benches.seven_post()
    t = time.perf_counter()
    with threadpool_limits(1):
        excite = car.identification_drive(args.identify, seed=1)
        model = ident.lstsq(excite, rig.run(excite), 1000, fs=rig.fs, ridge=1e-4)
    (folder / "model.npz").write_bytes(model.npz())
    print(f"identified in {time.perf_counter() - t:.0f} s")

    rng = np.random.default_rng(2026)
    text = [
        '[programme]\nname = "7-post programme"\njoin = 0.5\n',
        '[campaign.rig]\nbench = "seven_post"\n[campaign.model]\nfile = "model.npz"\n',
        f'[campaign.method]\nname = "newton"\n[campaign.run]\niterations = {args.runs + 1}\n',
    ]
    for i in range(args.events):
        first = int(rng.integers(0, 4))
        lo = float(rng.uniform(5, 25))
        road = car.road_load(
            args.seconds,
            int(rng.integers(10_000)),
            speed=(lo, float(rng.uniform(lo + 5, 40))),
            classes=("ABCDE"[first], "ABCDE"[first + 1]),
            coherence=float(rng.uniform(0.1, 0.9)),
        )
        target = rig.run(road)
        io.write(
            folder / f"event{i:02d}.npz",
            io.TimeHistory(target, rig.fs, rig.output_names, rig.output_units),
        )
        text.append(f'[events.e{i:02d}]\ntarget = "event{i:02d}.npz"\n')
    for i in range(args.events):
        pause = 2.0 if i % 5 == 4 else 0.0
        text.append(
            f'[[sequence]]\nevent = "e{i:02d}"\nrepeats = {args.repeats}\n'
            f"level = {(1.0, 0.9, 0.8)[i % 3]}\npause = {pause}\n"
        )
    (folder / "programme.toml").write_text("".join(text))

    out = folder / "built"
    t = time.perf_counter()
    code = cli.main(["programme", str(folder / "programme.toml"), "--out", str(out), "-q"])
    if code != 0:
        raise SystemExit(f"dfid programme exited {code}")
    built = time.perf_counter() - t
    record = json.loads((out / "programme.json").read_text())
    nee = []
    for event in record["events"].values():
        session = Session.open(out / event["session"])
        nee.append(max(session.runs[event["run"]]["metrics"]["nee_db"]))
    print(
        f"{len(record['events'])} events of {args.seconds:g} s iterated ({args.runs} updates "
        f"each) in {built:.0f} s; worst-channel NEE median {np.median(nee):.1f} / worst "
        f"{max(nee):.1f} dB; {len(record['passes'])} passes, {record['seconds'] / 3600:.2f} h"
    )

    t = time.perf_counter()
    ms = np.asarray(record["exponents"])
    fs, join = record["fs"], record["join"]
    targets, drives = [], []
    for event, _, level, pause in record["passes"]:
        rest = int(round(pause * fs))
        e = record["events"][event]
        target = io.read(e["target"]).data
        targets += [schedule.pass_drive(target, fs, level, join), np.zeros((rest, target.shape[1]))]
        drive = io.read(out / e["drive"]).data
        drives += [schedule.pass_drive(drive, fs, level, join), np.zeros((rest, drive.shape[1]))]
    laid = np.concatenate(targets)
    del targets
    measured = damage_in_time(laid, laid.shape[0], ms)[0]
    del laid
    table = np.asarray(record["damage"])
    worst_gap = float(np.max(np.abs(table / measured - 1)))
    passes = sum(
        level**ms * np.asarray(record["events"][event]["damage"])
        for event, _, level, _ in record["passes"]
    )
    between = table / passes - 1  # what the cycles between events add
    whole = np.concatenate(drives)
    del drives
    broken = rig.limits.violations(whole, fs)
    del whole
    print(
        f"damage table against rainflow over the laid-out schedule ({len(ms)} exponents x "
        f"{table.shape[0]} channels): worst relative difference {worst_gap:.1e}; the sum over "
        f"the passes of each one's damage as repeated, against the table: {between.min():+.2%} "
        f"to {between.max():+.2%} (the cycles between events); the laid-out drive within the "
        f"rig's limits: {not broken} ({time.perf_counter() - t:.0f} s)"
    )
    if broken:
        print("  " + "; ".join(broken[:3]))

    t = time.perf_counter()
    done = play.play(out, wait=lambda seconds: None)
    print(
        f"played {len(done)} of {len(record['passes'])} passes in "
        f"{time.perf_counter() - t:.0f} s; flagged {sum(bool(p['flags']) for p in done)}"
    )


if __name__ == "__main__":
    main()
