"""Thesis Fig 6.10 (6.4): the condition number of each 3x2 tap matrix ``Ĝ[:, :, q]`` of the
quarter car's identified FIR bank, and of its frequency response ``Ĝ(f)``.

The tap matrices of a plant whose outputs are a displacement, a deflection and an
acceleration are ill-conditioned (the thesis: "each N x M frame must be full rank" for a
unique solution); per frequency line the conditioning is what an inverse-based ILC meets.
Written: ``fig_6_10.png`` in ``--out``.

    python examples/thesis/fig_6_10.py [--out DIR]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from dfid import benches, ident


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("."))
    args = parser.parse_args(argv)
    car = benches.quarter_car()
    bench = benches.BENCHES["quarter_car"]
    drive = bench.drive(car, bench.seconds, 0)
    model = ident.lstsq(drive, car.run(drive), 4000, fs=car.fs)
    taps = model.taps.transpose(2, 0, 1)  # (Q, 3, 2)
    tap_cond = np.linalg.cond(taps[1:])  # tap 0 is zero: the plant is strictly proper
    f = np.linspace(0.1, 100.0, 1000)
    line_cond = np.linalg.cond(model.frf(f))
    print(
        f"tap matrices: condition number median {np.median(tap_cond):.3g}, "
        f"max {tap_cond.max():.3g}, {np.mean(tap_cond > 1e6):.0%} above 1e6"
    )
    print(
        f"frequency lines 0.1-100 Hz: median {np.median(line_cond):.3g}, "
        f"max {line_cond.max():.3g} at {f[np.argmax(line_cond)]:.1f} Hz"
    )
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(1, 2, figsize=(9, 3.5))
    a.semilogy(np.arange(1, taps.shape[0]), tap_cond)
    a.set(xlabel="tap q", ylabel="cond Ĝ[:, :, q]", title="tap matrices")
    b.loglog(f, line_cond)
    b.set(xlabel="Hz", ylabel="cond Ĝ(f)", title="frequency lines")
    fig.tight_layout()
    path = args.out / "fig_6_10.png"
    fig.savefig(path, dpi=120)
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
