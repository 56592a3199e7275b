"""Thesis Table 3.5: the first drive from the Fx-LMS delayed inverse (2.3.2.2, 3.4.2).

The inverse of the thesis's LMS model, L taps delayed by Δ, adapted by Fx-LMS with the
target plus a dither at 1 dB SNR as the reference (20 passes), applied to the target and
played once. Printed: the cascade ``(Ĝ * Ĝ⁻¹)`` at Δ (1 for a perfect inverse), NEE
reduction and maximum error, the thesis's beside ours; and the same first drive from a
regularised least-squares delayed inverse of the same size (``inverse.lstsq_inverse``).

    python examples/thesis/table_3_5.py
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
)

from dfid import inverse

SIZES = {"linear": (3000, 1000), "piecewise_linear": (3000, 1000)}
THESIS = {  # cascade at Δ, NEE reduction (dB), maximum error (mm)
    "linear": (0.0144, 47.11, 1.9),
    "piecewise_linear": (0.0150, 20.64, 12.1),
    "mild_cubic": (0.0146, 18.00, 21.2),
    "harsh_cubic": (0.0144, 14.68, 24.4),
}


def sizes(name: str) -> tuple[int, int]:
    return SIZES.get(name, (5000, 2000))


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_bench_option(parser)
    args = parser.parse_args(argv)
    header(
        "bench",
        "L / Δ",
        "cascade at Δ thesis",
        "ours",
        "NEE red. thesis (dB)",
        "ours",
        "max error thesis (mm)",
        "ours",
        "LS inverse: NEE red. (dB)",
    )
    for name, label in chosen(args.bench).items():
        rig, model, target = bench(name)
        taps, delay = sizes(name)
        inv = inverse.fxlms_inverse(model, taps, delay, target, passes=20)
        y = rig.run(through_inverse(inv, delay, target))
        ls = inverse.lstsq_inverse(model, taps, delay)
        y_ls = rig.run(through_inverse(ls, delay, target))
        thesis = THESIS[name]
        row(
            label,
            f"{taps} / {delay}",
            thesis[0],
            float(inverse.cascade(model, inv)[0, 0, delay]),
            thesis[1],
            reduction_db(y, target),
            thesis[2],
            max_error_mm(y, target),
            reduction_db(y_ls, target),
        )


if __name__ == "__main__":
    main()
