"""Thesis Table 3.4: the first drive from the ZMETC inverse (3.4.2) on each SISO bench.

H1 from the identification drive (nperseg 4096), a discrete transfer function of the
thesis's order (3 zeros, 3 poles) fitted to it, inverted by ZMETC (eq 3.10, 3000 taps),
applied to the target and played once. Printed: NEE reduction and maximum error, the
thesis's beside ours.

    python examples/thesis/table_3_4.py
"""

from __future__ import annotations

import argparse

from _thesis import (
    add_bench_option,
    bench,
    chosen,
    header,
    max_error_mm,
    reduction_db,
    row,
    through_inverse,
    transfer_function,
)

from dfid import inverse

THESIS = {  # NEE reduction (dB), maximum error (mm)
    "linear": (30.22, 4.7),
    "piecewise_linear": (21.48, 10.9),
    "mild_cubic": (10.88, 28.3),
    "harsh_cubic": (8.14, 33.4),
}


def first_drive(rig, target):
    inv, delay = inverse.zmetc_inverse(transfer_function(rig), 3000)
    return through_inverse(inv, delay, target)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_bench_option(parser)
    args = parser.parse_args(argv)
    header("bench", "NEE red. thesis (dB)", "ours", "max error thesis (mm)", "ours")
    for name, label in chosen(args.bench).items():
        rig, _, target = bench(name)
        y = rig.run(first_drive(rig, target))
        row(
            label,
            THESIS[name][0],
            reduction_db(y, target),
            THESIS[name][1],
            max_error_mm(y, target),
        )


if __name__ == "__main__":
    main()
