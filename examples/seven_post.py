"""A durability-size campaign on the 7-post rig: identify the car by least squares, then
replicate a road load it was not tuned for with Newton ILC and PT-Fx-LMS at their defaults.

The target is a rough-road load (ISO 8608 classes C-D at 8-20 m/s, weakly correlated
tracks), unlike the service target (classes A-C at 12-35 m/s). Each campaign runs through a
session like ``dfid replicate`` does, so every run is on disk and the campaign resumes after
a crash. Printed: the NEE of every channel after each run, the time the computer spent
between runs, and the peak memory.

    python examples/seven_post.py [--minutes 3] [--runs 10] [--out DIR]
"""

from __future__ import annotations

import argparse
import resource
import tempfile
import time
from pathlib import Path

import dfid
import dfid.io
from dfid import benches, ident
from dfid import seven_post as car
from dfid.campaign import Session
from dfid.campaign import run as record_runs


def campaign(name, rig, target, method, runs, folder):
    s = Session.create(
        folder / name, rig=rig, target=dfid.io.TimeHistory(target, rig.fs), model=method.model
    )
    t0 = time.perf_counter()
    played = [0.0]

    class Timed:
        def __init__(self):
            self.__dict__.update(dfid.rig.channels_of(rig))

        def run(self, u):
            t = time.perf_counter()
            y = rig.run(u)
            played[0] += time.perf_counter() - t
            return y

    r = record_runs(s, Timed(), method, iterations=runs + 1)
    computing = time.perf_counter() - t0 - played[0]
    rig_s = played[0]
    print(f"\n{name}: {r.runs - 1} updates, {computing:.1f} s computing, {rig_s:.1f} s on the rig")
    print("run  worst   " + " ".join(f"{n[-6:]:>7}" for n in rig.output_names))
    for i, row in enumerate(r.nee_db):
        mark = " " if r.accepted[i] else "x"
        print(f"{i:3d}{mark} {row.max():6.1f}  " + " ".join(f"{v:7.1f}" for v in row))
    return r


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=float, default=3.0)
    parser.add_argument("--runs", type=int, default=10)
    parser.add_argument("--pt-runs", type=int, default=30)
    parser.add_argument("--out", type=Path)
    args = parser.parse_args(argv)
    rig = benches.seven_post()
    t0 = time.perf_counter()
    excite = car.identification_drive(120.0, seed=1)
    model = ident.lstsq(excite, rig.run(excite), 1000, fs=rig.fs, ridge=1e-4)
    print(f"identified 7 x 12 x 1000 taps from 120 s in {time.perf_counter() - t0:.1f} s")
    drive = car.road_load(
        60 * args.minutes, seed=11, speed=(8.0, 20.0), classes=("C", "D"), coherence=0.2
    )
    target = rig.run(drive)
    print(f"target: {target.shape[0]} samples x {target.shape[1]} channels")
    with tempfile.TemporaryDirectory() as tmp:
        folder = args.out or Path(tmp)
        campaign("Newton ILC", rig, target, dfid.NewtonILC(model), args.runs, folder)
        campaign("PT-Fx-LMS", rig, target, dfid.PTFxLMS(model), args.pt_runs, folder)
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"\npeak RSS {peak:.0f} MiB")


if __name__ == "__main__":
    main()
