"""Thesis Figs 5.5 and 5.6 (5.3.2): EB-PT-Fx-LMS on the mild cubic with S = 200 and
μ_s = 5e8 diverges, and inside one sequence the rig's error has a minimum long before the
model's simulations level off.

Fig 5.5: 20 rig runs, each after 200 simulation passes: the simulation-domain NEE_s falls
while the rig's NEE_p grows. Fig 5.6: the fifth sequence again, with the drive after every
simulation pass s played on the rig: the rig's error energy is lowest at some s (the thesis:
12) and grows after it; Fast EB's eq 5.9 with c = 0.45 stops the sequence at the pass
printed. Written: ``fig_5_5.png`` in ``--out``.

    python examples/thesis/fig_5_5.py [--out DIR]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from _thesis import bench, header, row

import dfid
from dfid.methods.estimation import fast_eb_stops
from dfid.operator import ModelOperator


def sequence_on_the_rig(rig, model, target, drive, response, mu_s, sims):
    """One EB sequence (eqs 5.1-5.5) from the played ``drive``: the rig's error energy and
    the simulation deviation Δ_s (eq 5.7) after each pass."""
    op = ModelOperator(model, target.shape[0])
    z = op.apply(drive)
    goal = target + (z - response)
    u, rig_energy, deltas = drive, [], []
    for _ in range(sims):
        u = u + mu_s * op.adjoint(goal - z)
        z = op.apply(u)
        deltas.append(float(np.sum((z - response) ** 2)))
        rig_energy.append(float(np.sum((target - rig.run(u)) ** 2)))
    return np.array(rig_energy) / np.sum(target**2), deltas


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("."))
    parser.add_argument("--runs", type=int, default=20)
    args = parser.parse_args(argv)
    rig, model, target = bench("mild_cubic")
    mu_s, sims = 5e8, 200
    method = dfid.EBPTFxLMS(model, mu_s, sims=sims, output_weights=None)
    method.start(target, rig.fs)
    u = np.zeros((target.shape[0], 1))
    played = []
    header("run p", "NEE_p (dB)", "NEE_s after the sequence (dB)")
    for p in range(args.runs + 1):
        y = rig.run(u)
        played.append((u, y))
        nee_p = float(10 * np.log10(np.sum((target - y) ** 2) / np.sum(target**2)))
        row(p, nee_p, method.history[-1]["nee_sim_db"] if method.history else "")
        if p < args.runs:
            u = method.update(u, y, target - y)
    u4, y4 = played[4]
    energy, deltas = sequence_on_the_rig(rig, model, target, u4, y4, mu_s, sims)
    stop = next((s for s in range(3, sims + 1) if fast_eb_stops(deltas[:s], 0.45)), None)
    best = int(np.argmin(energy)) + 1
    print(
        f"\nFig 5.6 (fifth sequence): the rig's error is lowest after pass {best} "
        f"({10 * np.log10(energy[best - 1]):.1f} dB; thesis: pass 12), "
        f"{10 * np.log10(energy[-1]):.1f} dB after pass {sims}; "
        f"Fast EB (c = 0.45) stops at pass {stop}"
    )
    _plot(args.out / "fig_5_5.png", energy, best, stop)


def _plot(path: Path, energy, best, stop) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 3.5))
    s = np.arange(1, energy.size + 1)
    ax.plot(s, 10 * np.log10(energy), label="rig NEE after pass s")
    ax.axvline(best, color="g", ls=":", label=f"minimum (s = {best})")
    if stop:
        ax.axvline(stop, color="r", ls="--", label=f"Fast EB stop, c = 0.45 (s = {stop})")
    ax.set(xlabel="simulation pass s", ylabel="NEE (dB)", title="Fifth EB sequence, mild cubic")
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
