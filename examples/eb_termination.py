"""Thesis 5.3 (Figs 5.5-5.8): too many simulation passes make EB-PT-Fx-LMS diverge on a
nonlinear bench; the Fast EB termination (eqs 5.7-5.9) and the replication loop's step
relaxation each keep it in check.

S = 100 simulation passes per rig run at 0.9 of the stability limit, 15 rig runs. Printed:
NEE (dB) after runs 1, 4, 8 and 15, the best accepted NEE, and the simulation passes used.

    python examples/eb_termination.py [--runs 15] [--bench mild_cubic --bench harsh_cubic]
"""

from __future__ import annotations

import argparse

import numpy as np

import dfid
from dfid import benches, ident
from dfid.benches import spring_identification_drive

BENCHES = ("mild_cubic", "harsh_cubic")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=15)
    parser.add_argument("--bench", choices=BENCHES, action="append")
    args = parser.parse_args(argv)
    picks = sorted({min(p, args.runs) for p in (1, 4, 8, 15)})
    head = " | ".join(f"run {p}" for p in picks)
    print(f"| bench | variant | {head} | best | passes used |")
    print("|---" * (len(picks) + 4) + "|")
    for name in args.bench or BENCHES:
        rig = getattr(benches, name)()
        d = spring_identification_drive(fs=rig.fs)
        model = ident.lstsq(d, rig.run(d), 1000, fs=rig.fs)
        target = benches.service_target(rig)
        for label, c, relax in (
            ("EB, S = 100", None, False),
            ("Fast EB, c = 0.3", 0.3, False),
            ("Fast EB, c = 0.1", 0.1, False),
            ("EB, S = 100, step relaxation", None, True),
        ):
            method = dfid.EBPTFxLMS(model, sims=100, stop_ratio=c, safety=0.9)
            r = dfid.replicate(rig, target, method, iterations=args.runs + 1, relax=relax)
            nee = r.nee_db[:, 0]
            cells = " | ".join(f"{nee[min(i, len(nee) - 1)]:.1f}" for i in picks)
            best = nee[r.accepted].min()
            used = sum(h["sims"] for h in r.history)
            print(f"| {name} | {label} | {cells} | {best:.1f} | {used} |", flush=True)


if __name__ == "__main__":
    np.seterr(all="ignore")
    main()
