"""Thesis 3.4.1 / Fig 3.8: LMS identification of the four SISO benches.

A 25 s white-pink force (3 kN RMS about a -5 kN preload) is played on each bench; a 1000-tap
FIR is fitted by LMS over 100 passes and by least squares. The table gives the NEE (dB) of
each model's output on the identification record and on the service target's exact drive.

    python examples/identify_benches.py [--passes 100] [--safety 0.1]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from dfid import benches, ident, metrics
from dfid.benches import BENCHES as _ALL
from dfid.benches import SPRING, spring_identification_drive

BENCHES = {name: _ALL[name].make for name in SPRING}


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--passes", type=int, default=100)
    parser.add_argument("--safety", type=float, default=0.1)
    parser.add_argument("--taps", type=int, default=1000)
    args = parser.parse_args(argv)
    picks = sorted({0, 9, 49, args.passes - 1} & set(range(args.passes)))
    head = " | ".join(f"LMS pass {p + 1}" for p in picks)
    print(
        f"| bench | {head} | LMS a-priori, last pass | least squares | "
        "LMS on service target | LS on service target | LMS s |"
    )
    print("|---" * (len(picks) + 6) + "|")
    for name, make in BENCHES.items():
        rig = make()
        drive = spring_identification_drive(fs=rig.fs)
        y = rig.run(drive)
        t0 = time.perf_counter()
        lms = ident.lms(drive, y, args.taps, fs=rig.fs, passes=args.passes, safety=args.safety)
        seconds = time.perf_counter() - t0
        ls = ident.lstsq(drive, y, args.taps, fs=rig.fs)
        target, truth = benches.service_target(rig, return_drive=True)

        def db(model, u, d):
            return float(metrics.nee_db(d - model.simulate(u), d)[0])

        curve = 10 * np.log10(lms.nee_history[:, 0])
        prior = 10 * np.log10(lms.prior_nee_history[-1, 0])
        cells = " | ".join(f"{curve[p]:.1f}" for p in picks)
        print(
            f"| {name} | {cells} | {prior:.1f} | {db(ls, drive, y):.1f} | "
            f"{db(lms, truth, target):.1f} | {db(ls, truth, target):.1f} | {seconds:.2f} |"
        )


if __name__ == "__main__":
    main()
