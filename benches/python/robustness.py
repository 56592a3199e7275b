"""Robustness at the defaults: every method as a campaign gets it (least-squares model from the
bench's own identification drive, the method's default options), on random lap targets
nobody tuned for (`dfid.benches.lap_target`), with and without measurement noise.

Per bench, method and noise level: rig runs to reach -50 dB NEE (median and worst over the
targets; "-" if never within the budget), the final measured NEE (median, worst), and the
final drive's NEE when played on the noise-free rig (median): the floor a noisy measurement
hides.

    python benches/python/robustness.py [--targets 20] [--snr none 60 40 30] [--quick]
"""

from __future__ import annotations

import argparse
import os
import tomllib
import warnings
from concurrent.futures import ProcessPoolExecutor

import numpy as np

BUDGET = {"newton": 21, "pt": 101}


def _one(job: tuple[str, str, float | None, int, tuple]) -> dict:
    from threadpoolctl import threadpool_limits

    import dfid
    from dfid import benches, ident, methods

    bench, method, snr, seed, options = job
    # At 40 and 30 dB SNR the fit is known to fit noise: the table is the point here.
    warnings.simplefilter("ignore", ident.NoiseFitWarning)
    with threadpool_limits(1):
        spec = benches.BENCHES[bench]
        clean = spec.make()
        rig = clean if snr is None else clean.with_noise(snr, seed=1000 + seed)
        drive = spec.drive(rig, spec.seconds, 7)
        model = ident.lstsq(drive, rig.run(drive), spec.taps, fs=rig.fs, ridge=spec.ridge)
        target = benches.lap_target(clean, seed)
        result = dfid.replicate(
            rig, target, methods.build(method, model, **dict(options)), BUDGET[method]
        )
    nee = np.max(result.nee_db, axis=1)
    reached = np.flatnonzero(nee <= -50.0)
    floor = float(np.max(dfid.metrics.nee_db(target - clean.run(result.drive), target)))
    return {
        "job": job,
        "runs": int(reached[0]) if reached.size else None,
        "final": float(nee[result.accepted][-1]),
        "clean": floor,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--targets", type=int, default=20)
    parser.add_argument(
        "--benches", nargs="+", default=["linear", "piecewise_linear", "mild_cubic", "harsh_cubic"]
    )
    parser.add_argument("--methods", nargs="+", default=["newton", "pt"], choices=sorted(BUDGET))
    parser.add_argument("--snr", nargs="+", default=["none", "60", "40", "30"])
    parser.add_argument(
        "--option",
        action="append",
        default=[],
        metavar="METHOD.KEY=VALUE",
        help="a method option instead of its default (to compare), e.g. newton.refine=true",
    )
    parser.add_argument("--quick", action="store_true", help="1 target, no noise, two benches")
    args = parser.parse_args()
    if args.quick:
        args.targets, args.snr, args.benches = 1, ["none"], ["linear", "mild_cubic"]
    levels = [None if s == "none" else float(s) for s in args.snr]
    chosen: dict[str, list] = {m: [] for m in args.methods}
    for text in args.option:
        target, _, value = text.partition("=")
        m, _, key = target.partition(".")
        chosen[m].append((key, tomllib.loads(f"v = {value}")["v"]))
    jobs = [
        (b, m, snr, seed, tuple(chosen[m]))
        for b in args.benches
        for m in args.methods
        for snr in levels
        for seed in range(args.targets)
    ]
    with ProcessPoolExecutor(max_workers=min(len(jobs), os.cpu_count() or 1)) as pool:
        results = list(pool.map(_one, jobs))
    given = "; ".join(args.option) or "none"
    print(f"{args.targets} random lap targets per row (lap_target seeds 0..); options: {given}")
    print(
        "| bench | method | SNR (dB) | runs to -50 dB, median / worst "
        "| final NEE (dB), median / worst | on the clean rig, median |"
    )
    print("|---|---|---|---|---|---|")
    for b in args.benches:
        for m in args.methods:
            for snr in levels:
                rows = [r for r in results if r["job"][:3] == (b, m, snr)]
                runs = [r["runs"] for r in rows]
                worst = "-" if None in runs else str(max(runs))
                reached = sorted(r for r in runs if r is not None)
                median = str(int(np.median([r if r is not None else 10**9 for r in runs])))
                median = median if len(reached) * 2 > len(runs) else "-"
                final = [r["final"] for r in rows]
                clean = [r["clean"] for r in rows]
                print(
                    f"| {b} | {m} | {'none' if snr is None else f'{snr:g}'} | {median} / {worst} "
                    f"| {np.median(final):.1f} / {max(final):.1f} | {np.median(clean):.1f} |",
                    flush=True,
                )


if __name__ == "__main__":
    main()
