"""Why PT-Fx-LMS stalls on the harsh cubic (Table 4.1 (d), Table 5.1 (d)): the model's phase
against the rig's tangent along the target.

PT-Fx-LMS's pass ``u += μ Ĝᵀ e`` shrinks the error on a frequency line only where the
rig's response to a drive change, its tangent ``G_t(f)`` along the trajectory, is within 90°
of the model's ``Ĝ(f)``: the line's factor is ``1 - μ Ĝ(f)* G_t(f)``. The script runs 100
PT-Fx-LMS runs with the thesis's μ, estimates the tangent from the drive and response
changes of the last runs (H1 of ``Δu → Δy``, averaged over the run pairs), and prints where
the remaining error lies against that phase.

    python examples/thesis/harsh_cubic.py [--runs 100] [--bench harsh_cubic]
"""

from __future__ import annotations

import argparse

import numpy as np
from _thesis import NAMES, bench

import dfid
from dfid import ident
from dfid.metrics import welch

MU = {"linear": 4e9, "piecewise_linear": 4.6e9, "mild_cubic": 4.4e9, "harsh_cubic": 4.6e9}


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=100)
    parser.add_argument("--bench", choices=list(NAMES), default="harsh_cubic")
    args = parser.parse_args(argv)
    rig, model, target = bench(args.bench)
    method = dfid.PTFxLMS(model, mu=MU[args.bench], band="whole", output_weights=None)
    played: list[tuple[np.ndarray, np.ndarray]] = []

    def keep(run: int, info: dict) -> None:
        played.append((info["drive"], info["response"]))
        del played[:-11]

    r = dfid.replicate(rig, target, method, iterations=args.runs + 1, relax=False, callback=keep)
    nee = r.nee_db[:, 0]
    print(
        f"{NAMES[args.bench]}: NEE after {args.runs} runs {nee[-1]:.1f} dB "
        f"(best {np.nanmin(nee):.1f})"
    )
    fs, nperseg = rig.fs, 4096
    pairs = list(zip(played[:-1], played[1:], strict=True))
    du = np.concatenate([b[0] - a[0] for a, b in pairs])
    dy = np.concatenate([b[1] - a[1] for a, b in pairs])
    tangent_frf = ident.h1(du, dy, fs, nperseg=nperseg)
    f, tangent = tangent_frf.freqs, tangent_frf.H[:, 0, 0]
    model_frf = model.frf(f)[:, 0, 0]
    pee = welch(target - played[-1][1], fs, nperseg)[1][:, 0]
    pdd = welch(target, fs, nperseg)[1][:, 0]
    lag = np.degrees(np.angle(tangent * np.conj(model_frf)))
    wrong = np.abs(lag) > 90
    band = f <= 20
    print(
        f"lines up to 20 Hz where the model is more than 90° off the tangent: "
        f"{', '.join(f'{v:.2f}' for v in f[band & wrong]) or 'none'} Hz"
    )
    print(
        f"share of the remaining error on them: {pee[wrong].sum() / pee.sum():.0%} "
        f"(of the target's energy: {pdd[wrong].sum() / pdd.sum():.2%})"
    )
    print("  Hz   |Ĝ| / |G_t|   phase of G_t against Ĝ (°)   error (dB re target peak)")
    peak = pdd.max()
    for i in np.flatnonzero(band)[::2]:
        print(
            f"{f[i]:6.2f}   {abs(model_frf[i]) / abs(tangent[i]):9.2f}   {lag[i]:10.0f}"
            f"   {10 * np.log10(pee[i] / peak):10.1f}"
        )


if __name__ == "__main__":
    main()
