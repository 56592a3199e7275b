"""Fatigue-sensitive editing (`dfid.edit`) on a matrix of road loads nobody tuned for.

Targets: 7-post road loads (`dfid.seven_post.road_load`, the car's 12 responses) with the
seed, the ISO 8608 classes, the speed range and the track coherence drawn per target; and
6-channel "measured road" stand-ins: the four wheel accelerations and two body channels of
such a road. For each edit setting (window, join): the share of the duration cut, the
least damage kept over every channel and Basquin exponent 3-8, the in-band ASD's change
(its level, and its shape beyond the level), the joins, whether every global extreme and
every join stayed within bounds, the computing time. Median and worst over the targets.
Beside them, what the record allows: the share of 0.05 s windows that need not be kept
(the same covering LP, every extreme kept, no joins), a bound on any cut at that
resolution.

    python benches/python/editing.py [--targets 8] [--seconds 1200] [--keep 0.95] [--quick]
                                     [--defaults | --window 0.25 0.5 --join 0.1 0.8]
"""

from __future__ import annotations

import argparse
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from dfid import edit

SETTINGS = [(0.25, 0.1), (0.25, 0.5), (0.25, 0.8), (0.5, 0.8), (1.0, 0.8)]
CLASSES = ["ABC", "ABCD", "BCD", "ABCDE", "CDE", "AB"]


def road(seed: int, seconds: float) -> tuple[str, np.ndarray, np.ndarray]:
    """A 7-post road load drawn from ``seed``: its description, target and drive."""
    from dfid import benches, seven_post

    rng = np.random.default_rng(seed)
    classes = tuple(CLASSES[seed % len(CLASSES)])
    lo = float(rng.uniform(5, 20))
    speed = (lo, float(min(40.0, lo + rng.uniform(10, 25))))
    coherence = float(rng.uniform(0.1, 0.9))
    rig = benches.seven_post()
    drive = seven_post.road_load(seconds, seed, speed=speed, classes=classes, coherence=coherence)
    name = f"{''.join(classes)} {speed[0]:.0f}-{speed[1]:.0f} m/s coh {coherence:.1f}"
    return name, rig.run(drive), drive


BOUND_WINDOW = 0.05  # s


def bound(target: np.ndarray, fs: float, keep: float) -> float:
    """The share of ``BOUND_WINDOW`` windows a cut could drop and still keep ``keep`` of every
    channel's damage at every exponent of the edit, every extreme kept: the edit's own
    covering LP with no joins."""
    from dfid.edit.fatigue import _select
    from dfid.metrics import damage_in_time

    w = round(BOUND_WINDOW * fs)
    damage = damage_in_time(target, w, edit.EXPONENTS)
    share = (damage / damage.sum(axis=0)).reshape(damage.shape[0], -1)
    must = np.zeros(share.shape[0], bool)
    must[np.concatenate([target.argmax(axis=0), target.argmin(axis=0)]) // w] = True
    return float(1 - _select(share, must, keep, 1, 0.0).mean())


def _one(job: tuple[int, float, bool, float, list]) -> list[dict]:
    from threadpoolctl import threadpool_limits

    from dfid import benches, edit

    seed, seconds, six, keep, settings = job
    with threadpool_limits(1):
        name, target, drive = road(seed, seconds)
        if six:  # wheel accelerations and two body channels, as a measured road file has
            target = target[:, [0, 1, 2, 3, 8, 9]]
        limits = benches.seven_post().limits
        allowed = bound(target, 1000.0, keep)
        out = []
        for window, join in settings:
            start = time.perf_counter()
            e = edit.fatigue_edit(
                target,
                1000.0,
                keep_damage=keep,
                window=window,
                join=join,
                drive=None if six else drive,
                limits=None if six else limits,
            )
            spent = time.perf_counter() - start
            s = edit.edit_summary(target, e, band=(0.5, 50.0))
            within = True if six else not limits.violations(e.apply(drive), 1000.0)
            out.append(
                {
                    "target": f"{'6-ch ' if six else ''}{name}",
                    "setting": (window, join),
                    "shortened": s["shortened"],
                    "kept": float(s["damage_kept"].min()),
                    "asd_level": float(np.abs(s["asd_level_db"]).max()),
                    "asd_shape": float(s["asd_shape_db"].max()),
                    "joins": s["joins"],
                    "extremes": bool(s["extremes_kept"].all()),
                    "joins_within": s["joins_within"] and within,
                    "seconds": spent,
                    "bound": allowed,
                }
            )
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--targets", type=int, default=8)
    parser.add_argument("--seconds", type=float, default=1200.0)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--keep", type=float, default=0.95, help="keep_damage (0.95)")
    parser.add_argument("--defaults", action="store_true", help="only the default window, join")
    parser.add_argument("--window", type=float, nargs="+", help="these windows (s)")
    parser.add_argument("--join", type=float, nargs="+", help="these join lengths (s)")
    parser.add_argument("--quick", action="store_true", help="2 targets of 120 s (CI)")
    args = parser.parse_args()
    if args.quick:
        args.targets, args.seconds = 2, 120.0
    settings = [(edit.WINDOW, edit.JOIN)] if args.defaults else SETTINGS
    if args.window or args.join:  # each window with each join, the defaults where not given
        settings = [(w, j) for w in args.window or [edit.WINDOW] for j in args.join or [edit.JOIN]]
    jobs = [
        (s, args.seconds, six, args.keep, settings)
        for s in range(args.targets)
        for six in (False, True)
    ]
    with ProcessPoolExecutor(args.jobs) as pool:
        rows = [r for rs in pool.map(_one, jobs) for r in rs]
    print(f"{len(jobs)} targets of {args.seconds:g} s, keep_damage {args.keep:g}")
    print(
        "| target | window, join (s) | cut | least damage kept | ASD level / shape (dB) | joins "
        "| extremes, joins within | s |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(
            f"| {r['target']} | {r['setting'][0]:g}, {r['setting'][1]:g} | {r['shortened']:.1%} | "
            f"{r['kept']:.3f} | {r['asd_level']:.2f} / {r['asd_shape']:.2f} | {r['joins']} | "
            f"{r['extremes']}, {r['joins_within']} | {r['seconds']:.2f} |"
        )
    print()
    print(
        "| window, join (s) | targets | cut median / worst | bound median / worst "
        "| least damage kept worst "
        "| ASD shape worst (dB) | joins median | all extremes and joins within "
        "| s median / worst |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for setting in settings:
        for six in (False, True):
            sel = [
                r for r in rows if r["setting"] == setting and r["target"].startswith("6-ch") == six
            ]
            cut = np.array([r["shortened"] for r in sel])
            spent = np.array([r["seconds"] for r in sel])
            most = np.array([r["bound"] for r in sel])
            print(
                f"| {setting[0]:g}, {setting[1]:g} | {'6-ch' if six else '7-post'} | "
                f"{np.median(cut):.1%} / {cut.min():.1%} | "
                f"{np.median(most):.1%} / {most.min():.1%} | {min(r['kept'] for r in sel):.3f} | "
                f"{max(r['asd_shape'] for r in sel):.2f} | "
                f"{np.median([r['joins'] for r in sel]):.0f} | "
                f"{all(r['extremes'] and r['joins_within'] for r in sel)} | "
                f"{np.median(spent):.2f} / {spent.max():.2f} |"
            )


if __name__ == "__main__":
    main()
