"""Thesis 4.4.2-4.4.3 (Tables 4.2-4.3): adapting only inside time slices.

Case study 2: the exact drive of the service target with the drive smoothly zeroed in
5-7 s and 15-20 s. Case study 3: the exact drive, with the target smoothly zeroed in the same
slices. PT-Fx-LMS and Newton ILC adapt only inside the slices; the drive outside stays bit for
bit. Printed: NEE (dB) before and after, the largest error outside the slices (mm) and
whether the drive outside changed.

    python examples/time_slices.py [--runs 100]
"""

from __future__ import annotations

import argparse

import numpy as np

import dfid
from dfid import benches, ident
from dfid.benches import spring_identification_drive
from dfid.replicate import slice_mask

SLICES = [(5.0, 7.0), (15.0, 20.0)]


def smooth_notch(mask: np.ndarray, fs: float, ramp: float = 0.5) -> np.ndarray:
    """1 outside the slices, 0 inside, with half-cosine ramps of ``ramp`` s inside them."""
    w = np.ones(mask.size)
    n = int(ramp * fs)
    edges = np.flatnonzero(np.diff(mask.astype(int)))
    for start, stop in zip(edges[::2] + 1, edges[1::2] + 1, strict=True):
        w[start:stop] = 0.0
        r = 0.5 + 0.5 * np.cos(np.pi * np.arange(n) / n)
        w[start : start + n] = r
        w[stop - n : stop] = r[::-1]
    return w


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=100)
    args = parser.parse_args(argv)
    print(
        "| bench | case | method | NEE before | NEE after | max error outside (mm) | "
        "drive outside unchanged |"
    )
    print("|---|---|---|---|---|---|---|")
    for name in ("linear", "piecewise_linear", "mild_cubic", "harsh_cubic"):
        rig = getattr(benches, name)()
        fs = rig.fs
        d = spring_identification_drive(fs=fs)
        model = ident.lstsq(d, rig.run(d), 1000, fs=fs)
        target, truth = benches.service_target(rig, return_drive=True)
        mask = slice_mask(SLICES, target.shape[0], fs)
        notch = smooth_notch(mask, fs)[:, None]
        cases = {
            "2: drive zeroed": (target, truth * notch),
            "3: target zeroed": (target * notch, truth),
        }
        for case, (goal, start) in cases.items():
            for label, method, runs in (
                ("PT-Fx-LMS", dfid.PTFxLMS(model), args.runs),
                (
                    "Newton ILC (full error)",
                    dfid.NewtonILC(model, refine=True, full_error=True),
                    min(args.runs, 20),
                ),
            ):
                r = dfid.replicate(
                    rig, goal, method, iterations=runs + 1, drive=start, slices=SLICES
                )
                outside = np.abs(r.error[~mask]).max() * 1e3
                same = bool(np.array_equal(r.drive[~mask], start[~mask]))
                best = r.nee_db[r.accepted, 0].min()
                print(
                    f"| {name} | {case} | {label} | {r.nee_db[0, 0]:.1f} | {best:.1f} | "
                    f"{outside:.2f} | {same} |",
                    flush=True,
                )


if __name__ == "__main__":
    main()
