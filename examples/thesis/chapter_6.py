"""Thesis chapter 6 (6.3-6.4): MIMO drive files against known ground-truth drives, the
thesis's way: LMS models (normalized: the thesis's plain step diverges here), the adaptive
(Fx-LMS) inverse for time-domain ILC with μ = 0.15, and PT-Fx-LMS with eq 6.1's per-path
steps (factor of safety 50).

Case 1: the 2x2 order-4 plant (``random_mimo(2, 2, 4, seed=3)``, our stand-in for MATLAB's
``drss``), a 1 s target from smooth random drives, 100 runs. Case 2: the 3x2 quarter car, an
ISO 8608 class D road at 20 m/s and an aero load, 25 s, 200 runs; eq 6.1's steps diverge on
it (see ``docs/thesis.md``), so PT-Fx-LMS takes the step from the model's largest singular
value there. Each case also runs PT-Fx-LMS at dfid's defaults (the per-line step).
Printed: output NEE per channel and drive NEE against the ground truth (dB); the thesis
reports 16 and 33 dB of drive NEE reduction for PT-Fx-LMS on case 1 and PT-Fx-LMS ahead of
the ILC.

    python examples/thesis/chapter_6.py [--runs 100]
"""

from __future__ import annotations

import argparse

import numpy as np
from _thesis import header, row

import dfid
from dfid import DaqError, DivergenceError, benches, ident, inverse, metrics, signals


def smooth_drive(seconds: float, fs: float, channels: int, seed: int) -> np.ndarray:
    x = signals.white_pink_noise(seconds, fs, f1=5.0, f2=50.0, channels=channels, seed=seed)
    return signals.taper(x, fs, 0.1 * seconds)


def compare(label, rig, truth, model, methods, runs):
    target = rig.run(truth)
    for name, method in methods.items():
        try:
            r = dfid.replicate(rig, target, method, iterations=runs + 1, relax=False)
        except DivergenceError as e:  # the thesis has no step relaxation to catch it
            row(label, name, "", f"diverged: {str(e).split(':')[0]}", "")
            continue
        except DaqError as e:  # a drive blowing up: the gate refuses its measurement
            row(label, name, "", f"diverged: {str(e).split(' failed')[0]} failed the gate", "")
            continue
        out = " / ".join(f"{v:.1f}" for v in r.nee_db[-1])
        drive = " / ".join(f"{v:.1f}" for v in metrics.nee_db(r.drive - truth, truth))
        row(label, name, r.runs - 1, out, drive)


PLANTS = ("2x2", "quarter_car")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=100)
    parser.add_argument(
        "--plant", choices=PLANTS, action="append", help="a plant (again for more; all)"
    )
    args = parser.parse_args(argv)
    header("plant", "method", "runs", "output NEE per channel (dB)", "drive NEE vs truth (dB)")

    plants = args.plant or PLANTS
    if "2x2" in plants:
        two_by_two(args.runs)
    if "quarter_car" in plants:
        quarter_car(args.runs)


def two_by_two(runs: int) -> None:
    rig = benches.random_mimo(2, 2, 4, seed=3)
    x = signals.white_pink_noise(20.0, rig.fs, f1=20.0, f2=200.0, channels=2, seed=1)
    # The thesis's plain LMS diverges on this band-limited MIMO drive at half its eq 2.28
    # bound (a bound in the mean only): dfid's default, the plain step at 0.1 guarded by the
    # normalized one, is used instead.
    model = ident.lms(x, rig.run(x), 60, fs=rig.fs, passes=20)
    truth = smooth_drive(1.0, rig.fs, 2, seed=2)
    inv = inverse.fxlms_inverse(model, 120, 60, rig.run(truth), passes=20)
    compare(
        "2x2",
        rig,
        truth,
        model,
        {
            "time ILC, Fx-LMS inverse, μ = 0.15": dfid.TimeILC(inv, 60, gain=0.15),
            "PT-Fx-LMS, eq 6.1, fos = 50": dfid.PTFxLMS(
                model, step="eq6.1", fos=50.0, band="whole", output_weights=None
            ),
            "PT-Fx-LMS, dfid's defaults (per-line step)": dfid.PTFxLMS(model),
        },
        runs,
    )


def quarter_car(runs: int) -> None:
    car = benches.quarter_car()
    bench = benches.BENCHES["quarter_car"]
    drive = bench.drive(car, bench.seconds, 0)
    model = ident.lms(drive, car.run(drive), 4000, fs=car.fs, passes=5)
    road = signals.iso8608_road(25.0, car.fs, speed=20.0, road_class="D", seed=6)[:, 0]
    aero = -2000.0 * (1 + 0.5 * np.sin(2 * np.pi * 0.1 * np.arange(road.size) / car.fs))
    truth = signals.taper(np.column_stack([aero, road]), car.fs, 2.0)
    target = car.run(truth)
    methods = {
        "PT-Fx-LMS, largest-singular-value step": dfid.PTFxLMS(model, step="svd"),
        "PT-Fx-LMS, dfid's defaults (per-line step)": dfid.PTFxLMS(model),
    }
    try:  # outputs in m, m and m/s²: the filtered references span orders of magnitude
        inv = inverse.fxlms_inverse(model, 8000, 4000, target, passes=5, safety=0.05)
        methods["time ILC, Fx-LMS inverse, μ = 0.15"] = dfid.TimeILC(inv, 4000, gain=0.15)
    except DivergenceError as e:
        row("quarter car 3x2", "time ILC, Fx-LMS inverse", 0, f"the inverse diverged: {e}", "")
    compare(
        "quarter car 3x2",
        car,
        truth,
        model,
        methods,
        2 * runs,
    )


if __name__ == "__main__":
    main()
