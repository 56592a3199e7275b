"""Thesis Fig 2.6 (2.3.2.1): adaptive inverse modelling by plain LMS, without and with a
delay.

The plant's response to the identification drive is the LMS filter's input and the drive
itself (delayed by Δ samples, Fig 2.6b; undelayed, Fig 2.6a) its desired output, so the
filter converges to the plant's (delayed) inverse. Printed per bench and Δ: the cascade
``(Ĝ * Ĝ⁻¹)`` at Δ (1 for a perfect inverse) and the NEE reduction of the first drive that
inverse makes of the target. Without a delay the strictly proper benches have no causal
inverse; the rule of thumb Δ = L/2 is the thesis's.

    python examples/thesis/fig_2_6.py [--taps 2000] [--passes 20]
"""

from __future__ import annotations

import argparse

import numpy as np
from _thesis import add_bench_option, bench, chosen, header, reduction_db, row, through_inverse

from dfid import ident, inverse
from dfid.benches import spring_identification_drive


def lms_inverse(rig, taps: int, delay: int, passes: int):
    x = spring_identification_drive(fs=rig.fs)
    y = rig.run(x)
    wanted = np.vstack([np.zeros((delay, 1)), x[: x.shape[0] - delay]])
    return ident.lms(y, wanted, taps, fs=rig.fs, normalized=False, passes=passes)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--taps", type=int, default=2000)
    parser.add_argument("--passes", type=int, default=20)
    add_bench_option(parser)
    args = parser.parse_args(argv)
    header("bench", "Δ", "cascade at Δ", "first drive: NEE reduction (dB)")
    for name, label in chosen(args.bench).items():
        rig, model, target = bench(name)
        for delay in (0, args.taps // 2):
            inv = lms_inverse(rig, args.taps, delay, args.passes)
            y = rig.run(through_inverse(inv, delay, target))
            row(
                label,
                delay,
                float(inverse.cascade(model, inv)[0, 0, delay]),
                reduction_db(y, target),
            )


if __name__ == "__main__":
    main()
