"""Thesis Table 5.1 (5.3.1): 50 rig runs from a zero drive: time-domain ILC, PT-Fx-LMS and
EB-PT-Fx-LMS with the thesis's step sizes and simulation counts.

The models and inverses are Table 4.1's. No step relaxation. Printed: NEE reduction after
the last run (and the best) beside the thesis's; for EB the thesis reports NEE_p (eq 5.6),
the rig's, as here.

    python examples/thesis/table_5_1.py [--runs 50]
"""

from __future__ import annotations

import argparse

import numpy as np
from _thesis import add_bench_option, bench, chosen, header, row
from table_4_1 import methods

import dfid

THESIS = {  # (μ_s, S, NEE reduction dB) for EB-PT-Fx-LMS; time ILC and PT-Fx-LMS (dB)
    "linear": ((1e9, 50, 63.33), 54.08, 50.49),
    "piecewise_linear": ((8e8, 50, 61.29), 54.99, 50.90),
    "mild_cubic": ((1e8, 85, 53.18), 53.49, 51.04),
    "harsh_cubic": ((8e7, 70, 52.10), 54.19, 51.27),
}


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=50)
    add_bench_option(parser)
    args = parser.parse_args(argv)
    header("bench", "method", "parameters", "thesis (dB)", "ours, last run", "ours, best run")
    for name, label in chosen(args.bench).items():
        rig, model, target = bench(name)
        (mu_s, sims, eb_db), ilc_db, pt_db = THESIS[name]
        table_4_1 = methods(name, rig, model, target, lstsq=False)
        runs = {
            "time ILC": ("μ = 0.2", ilc_db, table_4_1["time ILC"][1]),
            "PT-Fx-LMS": (f"μ = {table_4_1['PT-Fx-LMS'][0]:.2g}", pt_db, table_4_1["PT-Fx-LMS"][1]),
            "EB-PT-Fx-LMS": (
                f"μ_s = {mu_s:.2g}, S = {sims}",
                eb_db,
                dfid.EBPTFxLMS(model, mu_s, sims=sims, output_weights=None),
            ),
        }
        for method, (params, thesis, made) in runs.items():
            r = dfid.replicate(rig, target, made, iterations=args.runs + 1, relax=False)
            nee = r.nee_db[:, 0]
            row(label, method, params, thesis, float(-nee[-1]), float(-np.nanmin(nee)))


if __name__ == "__main__":
    main()
