"""Thesis chapter 7, Table 7.1 / 7.2: the acoustic experiment matrix on the simulated room.

SISO, SIMO, MISO and MIMO x unshifted / shifted layouts x sine / speech targets. The targets
are always recorded in the unshifted layout from known speaker inputs; a shifted run moves
the microphones (Fig 7.6), re-identifies the paths and replicates the same target. Drives are
found with the model in the loop (7.2.3) and every one is validated on the room.

Printed: the spectral NEE reduction (dB, Table 7.2's quantity: first run minus last, per
microphone) of the measured response, then the final spectral NEE of the measurement and of
the model output, the drive NEE against the ground truth (unshifted only, after removing the
acquisition delay), and, for the shifted layout, what the old unshifted model gets.

    python examples/acoustic_matrix.py [--runs 30] [--method pt|newton] [--seconds 40]
                                       [--loop model|measured]

``--loop measured`` drives the update by each acquisition aligned (latency and clock drift)
to the model's prediction instead, and plays every run on the room.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import dfid
from dfid import acoustic
from dfid.daq import AcousticRoom


def method_for(name, model):
    if name == "pt":
        return dfid.PTFxLMS(model)
    return dfid.NewtonILC(model)


def fmt(values) -> str:
    return "[" + ", ".join(f"{v:.1f}" for v in np.atleast_1d(values)) + "]"


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=30, help="model-in-the-loop iterations")
    ap.add_argument("--method", choices=("pt", "newton"), default="pt")
    ap.add_argument("--seconds", type=float, default=40.0, help="identification chirp length")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--configs", nargs="*", default=list(acoustic.CONFIGURATIONS))
    ap.add_argument("--loop", choices=("model", "measured"), default="model")
    args = ap.parse_args(argv)

    def loop(rig, model, target):
        method = method_for(args.method, model)
        if args.loop == "measured":
            return acoustic.measured_in_the_loop(rig, model, target, method, args.runs)
        return acoustic.model_in_the_loop(
            rig, model, target, method, args.runs, validate_every=args.runs
        )

    rows = []
    start = time.perf_counter()
    for config in args.configs:
        speakers, mics = acoustic.CONFIGURATIONS[config]

        def room(layout: str, speakers=speakers, mics=mics) -> AcousticRoom:
            return AcousticRoom(layout, speakers=speakers, mics=mics, seed=args.seed)

        unshifted, shifted = room("unshifted"), room("shifted")
        models = {
            "unshifted": acoustic.identify_paths(unshifted, seconds=args.seconds).model,
            "shifted": acoustic.identify_paths(shifted, seconds=args.seconds).model,
        }
        for kind in ("sine", "speech"):
            target, truth = acoustic.record_target(room("unshifted"), kind)
            for layout, rig in (("unshifted", unshifted), ("shifted", shifted)):
                model = models[layout]
                res = loop(rig, model, target)
                drive_nee = None
                if layout == "unshifted":
                    u = dfid.align(res.drives[-1], truth, fs=rig.fs).aligned
                    drive_nee = dfid.metrics.nee_db(truth - u, truth)
                stale = None
                if layout == "shifted":
                    stale = loop(rig, models["unshifted"], target).spectral_nee_db[-1]
                rows.append((config, kind, layout, res, drive_nee, stale))
                print(
                    f"{config} {kind:6s} {layout:9s} reduction {fmt(res.reduction_db)} dB "
                    f"({time.perf_counter() - start:.0f} s)",
                    flush=True,
                )

    what = f"{args.method}, {args.runs} runs, {args.loop} in the loop"
    print(f"\n### Spectral NEE reduction (dB), {what} (Table 7.2)\n")
    print("| system | sine, unshifted | sine, shifted | speech, unshifted | speech, shifted |")
    print("|---|---|---|---|---|")
    for config in args.configs:
        cells = {(k, lay): r for c, k, lay, r, _, _ in rows if c == config}
        print(
            f"| {config} | "
            + " | ".join(
                fmt(cells[(k, lay)].reduction_db)
                for k in ("sine", "speech")
                for lay in ("unshifted", "shifted")
            )
            + " |"
        )
    print("\n### Detail: final spectral NEE (dB) measured / model, drive NEE vs ground truth\n")
    print("| system | target | layout | measured | model | drive vs truth | stale model |")
    print("|---|---|---|---|---|---|---|")
    for config, kind, layout, res, drive_nee, stale in rows:
        print(
            f"| {config} | {kind} | {layout} | {fmt(res.spectral_nee_db[-1])} | "
            f"{fmt(res.model_spectral_nee_db[-1])} | "
            f"{'—' if drive_nee is None else fmt(drive_nee)} | "
            f"{'—' if stale is None else fmt(stale)} |"
        )
    print(f"\ntotal {time.perf_counter() - start:.1f} s")


if __name__ == "__main__":
    main()
