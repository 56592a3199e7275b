"""The measurement gate on injected faults: how many faulty measurements it catches and how
many healthy ones it flags, at its defaults.

Per bench: a least-squares model identified on the noisy rig (the bench's own drive), then
healthy runs and runs with each fault of `dfid.faults.FaultyRig` (a channel dropping to zero
mid-run, a stuck channel, a 10 ms latency jump, a gain 6 dB off, NaNs). Each run plays a
drive nobody tuned for: the bench's identification drive from another seed, or a random lap
target's exact drive, at a random level (0.2-1). One acquisition each (no retry), 40 dB SNR.

    python benches/python/gate_faults.py [--runs 250] [--snr 40] [--quick]
"""

from __future__ import annotations

import argparse
import os
import warnings
from concurrent.futures import ProcessPoolExecutor

import numpy as np

BENCHES = ("linear", "mild_cubic", "piecewise_linear", "quarter_car", "random_mimo")
SECONDS = {"quarter_car": 20.0}


def _make(bench: str):
    from dfid import benches

    if bench == "random_mimo":
        return benches.random_mimo(3, 2, 6, seed=5)
    return benches.BENCHES[bench].make()


def _one(job: tuple[str, float, int, int]) -> dict:
    from threadpoolctl import threadpool_limits

    from dfid import benches, faults, ident
    from dfid.gate import DEFAULT_GATE as gate

    bench, snr, runs, seed = job
    warnings.simplefilter("ignore", ident.NoiseFitWarning)
    with threadpool_limits(1):
        spec = benches.BENCHES[bench]
        clean = _make(bench)
        rig = clean.with_noise(snr, seed=seed)
        drive = spec.drive(rig, spec.seconds, 7)
        model = ident.lstsq(drive, rig.run(drive), spec.taps, fs=rig.fs, ridge=spec.ridge)
        rng = np.random.default_rng(seed)
        seconds = SECONDS.get(bench, 10.0)
        counts = {kind: [0, 0] for kind in ("healthy", *faults.FAULTS)}
        flagged_by: dict[str, int] = {}
        for i in range(runs):
            if spec.service and rng.uniform() < 0.5:
                _, u = benches.lap_target(clean, int(rng.integers(1 << 30)), return_drive=True)
                u = u[: int(seconds * rig.fs)]
            else:
                u = spec.drive(rig, seconds, int(rng.integers(1000, 1 << 30)))
            level = rng.uniform(0.2, 1.0)
            # The run before, as in a replication: a drive much like this one (within 10 %).
            before = u * level * rng.uniform(0.9, 1.1)
            last = (before, rig.run(before))
            u = u * level
            p, local = gate.predict(model, u, last)
            for kind in counts:
                source = rig if kind == "healthy" else faults.FaultyRig(rig, kind, seed=i)
                found = gate.inspect(u, source.run(u), rig.fs, prediction=p, local=local)
                counts[kind][0] += bool(found)
                counts[kind][1] += 1
                if kind == "healthy" and found:
                    flagged_by[found[0].check] = flagged_by.get(found[0].check, 0) + 1
        return {"bench": bench, "counts": counts, "flagged_by": flagged_by}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=250, help="runs per bench and kind")
    parser.add_argument("--snr", type=float, default=40.0)
    parser.add_argument("--benches", nargs="+", default=list(BENCHES))
    parser.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--quick", action="store_true", help="a few runs, to keep it alive")
    args = parser.parse_args()
    runs = 4 if args.quick else args.runs
    jobs = [(b, args.snr, runs, 11 + n) for n, b in enumerate(args.benches)]
    with ProcessPoolExecutor(args.jobs) as pool:
        results = list(pool.map(_one, jobs))
    kinds = list(results[0]["counts"])
    print(f"measurement gate at its defaults, {args.snr:g} dB SNR, {runs} runs per cell")
    print("| bench | " + " | ".join(kinds) + " |")
    print("|---" * (len(kinds) + 1) + "|")
    totals = {k: [0, 0] for k in kinds}
    for r in results:
        cells = []
        for k in kinds:
            hit, n = r["counts"][k]
            totals[k][0] += hit
            totals[k][1] += n
            cells.append(f"{100 * hit / n:.1f} %")
        print(f"| {r['bench']} | " + " | ".join(cells) + " |")
        if r["flagged_by"]:
            print(f"|   healthy flagged by | {r['flagged_by']} |")
    print(
        "| all | " + " | ".join(f"{100 * totals[k][0] / totals[k][1]:.1f} %" for k in kinds) + " |"
    )
    print("(healthy: runs flagged, a false alarm; each fault: runs caught)")


if __name__ == "__main__":
    main()
