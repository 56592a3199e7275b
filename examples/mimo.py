"""Thesis chapter 6: MIMO drive file identification with known ground-truth drives.

Case 1 (6.3): a 2x2 minimum-phase ``random_mimo`` plant of order 4, a 1 s target made by
playing smooth random ground-truth drives. Case 2 (6.4): the 3x2 quarter car (aero force and
road input; sprung displacement, suspension deflection, sprung acceleration) with an ISO 8608
class D road at 20 m/s and an aero load as the ground truth, 25 s. Models are least-squares
FIRs from white-pink identification drives. Printed per method: output NEE per channel and
the drive NEE against the ground truth (dB), after the given runs.

    python examples/mimo.py [--runs 200]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import dfid
from dfid import benches, ident, metrics, signals


def smooth_drive(seconds: float, fs: float, channels: int, seed: int) -> np.ndarray:
    x = signals.white_pink_noise(seconds, fs, f1=5.0, f2=50.0, channels=channels, seed=seed)
    return signals.taper(x, fs, 0.1 * seconds)


def study(label, rig, truth, model, runs, newton_runs):
    target = rig.run(truth)
    for name, method, n_runs in (
        ("PT-Fx-LMS", dfid.PTFxLMS(model), runs),
        ("Newton ILC", dfid.NewtonILC(model), newton_runs),
    ):
        t0 = time.perf_counter()
        r = dfid.replicate(rig, target, method, iterations=n_runs + 1)
        out = " ".join(f"{v:7.1f}" for v in r.nee_db[r.accepted][-1])
        drive = " ".join(f"{v:7.1f}" for v in metrics.nee_db(r.drive - truth, truth))
        seconds = time.perf_counter() - t0
        print(f"| {label} | {name} | {r.runs - 1} | {out} | {drive} | {seconds:.1f} |", flush=True)


PLANTS = ("2x2", "quarter_car")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=200)
    parser.add_argument("--newton-runs", type=int, default=20)
    parser.add_argument(
        "--plant", choices=PLANTS, action="append", help="a plant (again for more; all)"
    )
    args = parser.parse_args(argv)
    print("| plant | method | runs | output NEE per channel (dB) | drive NEE vs truth (dB) | s |")
    print("|---|---|---|---|---|---|")

    plants = args.plant or PLANTS
    if "2x2" in plants:
        two_by_two(args)
    if "quarter_car" in plants:
        quarter_car(args)


def two_by_two(args) -> None:
    rig = benches.random_mimo(2, 2, 4, seed=3)
    fs = rig.fs
    x = signals.white_pink_noise(20.0, fs, f1=20.0, f2=200.0, channels=2, seed=1)
    model = ident.lstsq(x, rig.run(x), 60, fs=fs)
    study(
        "random MIMO 2x2", rig, smooth_drive(1.0, fs, 2, seed=2), model, args.runs, args.newton_runs
    )


def quarter_car(args) -> None:
    car = benches.quarter_car()
    fs = car.fs
    ident_drive = np.column_stack(
        [
            1500.0 * signals.white_pink_noise(60.0, fs, f1=2.0, f2=50.0, seed=4)[:, 0],
            0.01 * signals.white_pink_noise(60.0, fs, f1=2.0, f2=50.0, seed=5)[:, 0],
        ]
    )
    model = ident.lstsq(ident_drive, car.run(ident_drive), 4000, fs=fs)
    road = signals.iso8608_road(25.0, fs, speed=20.0, road_class="D", seed=6)[:, 0]
    aero = -2000.0 * (1 + 0.5 * np.sin(2 * np.pi * 0.1 * np.arange(road.size) / fs))
    truth = signals.taper(np.column_stack([aero, road]), fs, 2.0)
    study("quarter car 3x2", car, truth, model, args.runs, args.newton_runs)


if __name__ == "__main__":
    main()
