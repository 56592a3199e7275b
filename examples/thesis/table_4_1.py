"""Thesis Table 4.1 (Case Study 1, 4.4.1): 100 rig runs from a zero drive with the thesis's
step sizes.

Frequency-domain ILC with the thesis's μ on the model the ZMETC inverse comes from (the
3-zero, 3-pole transfer function of Table 3.4, inverted per line, eq 2.33), from a zero
drive and, as the thesis's 49 dB need, with a full first step (Table 3.4's drive); time-domain
ILC with the Fx-LMS delayed inverse of Table 3.5 and μ = 0.2, PT-Fx-LMS with the thesis's
μ on its LMS model (the literal whole-band step, no output weights). No step relaxation:
the thesis has none. Printed: NEE reduction after the last run (and the best run) beside the
thesis's. ``--lstsq`` repeats it with dfid's least-squares model and inverse instead.

    python examples/thesis/table_4_1.py [--runs 100] [--lstsq] [--bench NAME ...]
"""

from __future__ import annotations

import argparse

import numpy as np
from _thesis import NAMES, bench, header, lstsq_model, row, transfer_function
from table_3_5 import sizes

import dfid
from dfid import FirModel, inverse

THESIS = {  # (μ, NEE reduction dB) for frequency ILC, time ILC, PT-Fx-LMS
    "linear": ((0.025, 49.29), (0.2, 56.93), (4e9, 52.62)),
    "piecewise_linear": ((0.033, 46.72), (0.2, 58.45), (4.6e9, 53.10)),
    "mild_cubic": ((0.031, 31.70), (0.2, 56.18), (4.4e9, 53.15)),
    "harsh_cubic": ((0.038, 35.94), (0.2, 57.13), (4.6e9, 53.75)),
}


def methods(name, rig, model, target, lstsq):
    (mu_f, _), (mu_t, _), (mu_pt, _) = THESIS[name]
    tf = transfer_function(rig)
    frf = FirModel(tf.impulse(8000)[None, None, :], rig.fs)
    taps, delay = sizes(name)
    if lstsq:
        inv = inverse.lstsq_inverse(model, taps, delay)
    else:
        inv = inverse.fxlms_inverse(model, taps, delay, target, passes=20)
    return {
        "frequency ILC": (mu_f, dfid.FreqILC(frf, gain=mu_f, output_weights=None)),
        "frequency ILC, ZMETC first drive": (
            mu_f,
            dfid.FreqILC(frf, gain=mu_f, first_gain=1.0, output_weights=None),
        ),
        "time ILC": (mu_t, dfid.TimeILC(inv, delay, gain=mu_t)),
        "PT-Fx-LMS": (mu_pt, dfid.PTFxLMS(model, mu=mu_pt, band="whole", output_weights=None)),
    }


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=100)
    parser.add_argument("--lstsq", action="store_true")
    parser.add_argument("--bench", choices=list(NAMES), action="append")
    args = parser.parse_args(argv)
    header("bench", "method", "μ", "thesis (dB)", "ours, last run", "ours, best run")
    for name in args.bench or list(NAMES):
        label = NAMES[name]
        rig, model, target = bench(name)
        if args.lstsq:
            model = lstsq_model(rig)
        made = methods(name, rig, model, target, args.lstsq)
        thesis = dict(zip(("frequency ILC", "time ILC", "PT-Fx-LMS"), THESIS[name], strict=True))
        for method, (mu, made_method) in made.items():
            r = dfid.replicate(rig, target, made_method, iterations=args.runs + 1, relax=False)
            nee = r.nee_db[:, 0]
            known = thesis.get(method.split(",")[0], (None, ""))[1]
            row(label, method, mu, known, float(-nee[-1]), float(-np.nanmin(nee)))


if __name__ == "__main__":
    main()
