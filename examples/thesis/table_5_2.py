"""Thesis Table 5.2 (5.3.3): Fast EB-PT-Fx-LMS, P = 50 rig runs, the thesis's S, μ_s and
termination ratio c (eq 5.9).

Printed: the simulation passes the termination left (out of P × S) and the NEE reduction
after the last run, the thesis's beside ours.

    python examples/thesis/table_5_2.py [--runs 50]
"""

from __future__ import annotations

import argparse

import numpy as np
from _thesis import add_bench_option, bench, chosen, header, row

import dfid

THESIS = {  # S, μ_s, c, passes used, NEE reduction (dB)
    "linear": (50, 3e9, 0.1, 301, 56.29),
    "piecewise_linear": (200, 2e9, 0.2, 544, 57.21),
    "mild_cubic": (200, 5e8, 0.45, 598, 52.02),
    "harsh_cubic": (200, 2e8, 0.8, 1849, 52.28),
}


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=50)
    add_bench_option(parser)
    args = parser.parse_args(argv)
    header(
        "bench",
        "S / μ_s / c",
        "passes thesis",
        "ours",
        "NEE red. thesis (dB)",
        "ours, last",
        "ours, best",
    )
    for name, label in chosen(args.bench).items():
        rig, model, target = bench(name)
        sims, mu_s, c, passes, reduction = THESIS[name]
        method = dfid.EBPTFxLMS(model, mu_s, sims=sims, stop_ratio=c, output_weights=None)
        r = dfid.replicate(rig, target, method, iterations=args.runs + 1, relax=False)
        used = sum(h["sims"] for h in method.history)
        nee = r.nee_db[:, 0]
        row(
            label,
            f"{sims} / {mu_s:.2g} / {c}",
            f"{passes}/{args.runs * sims}",
            f"{used}/{args.runs * sims}",
            reduction,
            float(-nee[-1]),
            float(-np.nanmin(nee)),
        )


if __name__ == "__main__":
    main()
