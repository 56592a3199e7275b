"""Compute per rig run of the DFID methods (K = 25,000 samples, Q = 1,000 taps, SISO):
the literal PT-Fx-LMS pass (Rust), its FFT form, an EB run with 200 simulation passes, and a
Newton ILC update, as medians of repeated runs.

    python benches/python/methods_compare.py [--quick]
"""

from __future__ import annotations

import argparse

import numpy as np
from timing import median_seconds

import dfid
from dfid import FirModel


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args()
    k, q, repeats = (2_000, 100, 1) if args.quick else (25_000, 1_000, args.repeats)
    rng = np.random.default_rng(0)
    model = FirModel(rng.standard_normal((1, 1, q)) * np.exp(-np.arange(q) / (q / 5)), 1000.0)
    drive = rng.standard_normal((k, 1))
    target = model.simulate(rng.standard_normal((k, 1)))
    response = model.simulate(drive)
    error = target - response

    literal = dfid.PTFxLMS(model, fast=False)
    fast = dfid.PTFxLMS(model)
    for m in (literal, fast):
        m.start(target, 1000.0)
    eb = dfid.EBPTFxLMS(model, sims=200)
    eb.start(target, 1000.0)
    newton = dfid.NewtonILC(model)
    newton.start(target, 1000.0)

    rows = {
        "PT-Fx-LMS pass, literal (Rust)": median_seconds(
            lambda: literal.pass_(drive, error), repeats
        ),
        "PT-Fx-LMS pass, FFT": median_seconds(lambda: fast.pass_(drive, error), repeats),
        "EB run, 200 simulation passes": median_seconds(
            lambda: eb.update(drive, response, error), max(1, repeats // 3)
        ),
        "Newton ILC update": median_seconds(lambda: newton.update(drive, response, error), repeats),
    }
    print(f"Compute per rig run, K = {k}, Q = {q} (medians)")
    print(f"{'step':<34} {'ms':>10} {'ns/sample·tap':>14}")
    for name, t in rows.items():
        print(f"{name:<34} {t * 1e3:>10.2f} {t / (k * q) * 1e9:>14.3f}")
    ratio = rows["PT-Fx-LMS pass, literal (Rust)"] / rows["PT-Fx-LMS pass, FFT"]
    print(f"FFT pass is {ratio:.1f}x faster than the literal pass")


if __name__ == "__main__":
    main()
