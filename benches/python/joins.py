"""Join re-iteration (`replicate(..., slices=edit.slices(margin))`) on a matrix of 7-post
road loads nobody tuned for, against the full campaign of each road.

Per road (drawn as `editing.py` draws them: seed, ISO 8608 classes, speeds, coherence; the
identification drive's seed drawn too): Newton ILC iterates the whole road; the road is
fatigue-edited with that drive and the rig's limits, once per join length; the drive, cut by
the same edit, has only its joins iterated. It prints the cut, the joins, the worst channel's
NEE of the last accepted run of each campaign, and the gap between them (the goal: within
1 dB). Median and worst over the roads.

    python benches/python/joins.py [--targets 6] [--seconds 600] [--joins 0.1 0.3] [--runs 8]
                                   [--quick]
"""

from __future__ import annotations

import argparse
import time
import warnings
from concurrent.futures import ProcessPoolExecutor

import numpy as np
from editing import road

from dfid import edit


def _last(result) -> float:
    """The worst channel's NEE (dB) of the campaign's last accepted run."""
    return float(result.nee_db[result.accepted][-1].max())


def _one(job: tuple[int, float, tuple, int]) -> list[dict]:
    from threadpoolctl import threadpool_limits

    import dfid
    from dfid import benches, ident, seven_post

    seed, seconds, joins, runs = job
    warnings.simplefilter("ignore")  # the campaigns' reach and clip warnings
    with threadpool_limits(1):
        name, target, _ = road(seed, seconds)
        rig = benches.seven_post()
        excite = seven_post.identification_drive(120.0, seed=1000 + seed)
        model = ident.lstsq(excite, rig.run(excite), 1000, fs=rig.fs, ridge=1e-4)
        full = dfid.replicate(rig, target, dfid.NewtonILC(model), runs + 1)
        out = []
        for join in joins:
            e = edit.fatigue_edit(target, rig.fs, join=join, drive=full.drive, limits=rig.limits)
            short_target, short_drive = e.apply(target), e.apply(full.drive)
            slices = e.slices(edit.join_margin(model.n_taps, rig.fs))
            start = time.perf_counter()
            joined = dfid.replicate(
                rig,
                short_target,
                dfid.NewtonILC(model),
                runs + 1,
                drive=short_drive,
                slices=slices,
            )
            out.append(
                {
                    "target": name,
                    "join": join,
                    "shortened": e.shortened,
                    "joins": len(e.joins),
                    "sliced": sum(b - a for a, b in slices) * rig.fs / e.length,
                    "full": _last(full),
                    "cut": float(joined.nee_db[0].max()),
                    "joined": _last(joined),
                    "rejected": int((~joined.accepted).sum()),
                    "seconds": time.perf_counter() - start,
                }
            )
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--targets", type=int, default=6)
    parser.add_argument("--seconds", type=float, default=600.0)
    parser.add_argument("--joins", type=float, nargs="+", default=[edit.JOIN])
    parser.add_argument("--runs", type=int, default=8, help="updates of each campaign")
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--quick", action="store_true", help="1 road of 60 s, 1 update (CI)")
    args = parser.parse_args()
    if args.quick:
        args.targets, args.seconds, args.runs = 1, 60.0, 1
    jobs = [(s, args.seconds, tuple(args.joins), args.runs) for s in range(args.targets)]
    with ProcessPoolExecutor(args.jobs) as pool:
        rows = [r for rs in pool.map(_one, jobs) for r in rs]
    print(f"{args.targets} roads of {args.seconds:g} s, {args.runs} updates per campaign")
    print(
        "| road | join (s) | cut | joins | slices | full road (dB) | cut drive | joins iterated "
        "| gap | rejected | s |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(
            f"| {r['target']} | {r['join']:g} | {r['shortened']:.1%} | {r['joins']} | "
            f"{r['sliced']:.0%} | {r['full']:.1f} | {r['cut']:.1f} | {r['joined']:.1f} | "
            f"{r['joined'] - r['full']:+.1f} | {r['rejected']} | {r['seconds']:.0f} |"
        )
    print()
    print("| join (s) | cut median / worst | joins median | gap median / worst (dB) |")
    print("|---|---|---|---|")
    for join in args.joins:
        sel = [r for r in rows if r["join"] == join]
        cut = np.array([r["shortened"] for r in sel])
        gap = np.array([r["joined"] - r["full"] for r in sel])
        print(
            f"| {join:g} | {np.median(cut):.1%} / {cut.min():.1%} | "
            f"{np.median([r['joins'] for r in sel]):.0f} | "
            f"{np.median(gap):+.1f} / {gap.max():+.1f} |"
        )


if __name__ == "__main__":
    main()
