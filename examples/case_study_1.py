"""Thesis 4.4.1 (Table 4.1), 5.3 (Tables 5.1-5.2) and our Newton ILC: every method on every
SISO bench, drives initialised at zero, against the service target.

The model is a 1000-tap least-squares FIR from the 25 s white-pink identification drive.
Printed: NEE (dB) after 10, 20, 50 and 100 rig runs (or the last one a method made), and
the first run reaching -50 dB. Run 0 plays the zero drive; "runs to -50 dB" counts the
updated drives played after it.

    python examples/case_study_1.py [--runs 100] [--bench mild_cubic]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import dfid
from dfid import benches, ident, inverse
from dfid.benches import BENCHES as _ALL
from dfid.benches import SPRING, spring_identification_drive

BENCHES = {name: _ALL[name].make for name in SPRING}


def methods(model, frf, target, name):
    taps, delay = (3000, 1000) if name in ("linear", "piecewise_linear") else (5000, 2000)
    return {
        "PT-Fx-LMS": lambda: dfid.PTFxLMS(model),
        "EB-PT-Fx-LMS (S=20)": lambda: dfid.EBPTFxLMS(model, sims=20),
        "Fast EB (S=50, c=0.3)": lambda: dfid.EBPTFxLMS(model, sims=50, stop_ratio=0.3),
        "time ILC, Fx-LMS inverse": lambda: dfid.TimeILC(
            inverse.fxlms_inverse(model, taps, delay, target, passes=10), delay, gain=0.2
        ),
        "time ILC, LS inverse": lambda: dfid.TimeILC(
            inverse.lstsq_inverse(model, taps, delay), delay, gain=0.2
        ),
        "frequency ILC (H1, 0.5)": lambda: dfid.FreqILC(frf, gain=0.5),
        "Newton ILC": lambda: dfid.NewtonILC(model, refine=name != "linear"),
    }


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=100)
    parser.add_argument("--bench", choices=sorted(BENCHES), action="append")
    args = parser.parse_args(argv)
    picks = [p for p in (10, 20, 50, 100) if p <= args.runs]
    head = " | ".join(f"{p} runs" for p in picks)
    print(f"| bench | method | {head} | runs to -50 dB | relaxations | s |")
    print("|---" * (len(picks) + 5) + "|")
    for name in args.bench or list(BENCHES):
        rig = BENCHES[name]()
        drive = spring_identification_drive(fs=rig.fs)
        y = rig.run(drive)
        model = ident.lstsq(drive, y, 1000, fs=rig.fs)
        frf = ident.h1(drive, y, rig.fs, nperseg=4096)
        target = benches.service_target(rig)
        for label, make in methods(model, frf, target, name).items():
            t0 = time.perf_counter()
            r = dfid.replicate(rig, target, make(), iterations=args.runs + 1, tol_db=-300)
            seconds = time.perf_counter() - t0
            best = np.minimum.accumulate(np.where(r.accepted, r.nee_db[:, 0], np.inf))
            cells = " | ".join(f"{best[min(p, len(best) - 1)]:.1f}" for p in picks)
            hit = np.flatnonzero(best <= -50)
            reach = str(hit[0]) if hit.size else "—"
            print(
                f"| {name} | {label} | {cells} | {reach} | {len(r.relaxations)} | {seconds:.1f} |",
                flush=True,
            )


if __name__ == "__main__":
    main()
