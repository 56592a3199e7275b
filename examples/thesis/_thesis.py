"""What every script in ``examples/thesis`` shares: the thesis's benches, its model and its
target, and how its tables are printed.

The model is the thesis's (3.4.1): a 1000-tap FIR identified by plain LMS (``normalized=
False``, 100 passes) from the 25 s white-pink identification drive; the target is the
service target (the thesis's Figure 3.4 kind: 25 s at 1 kHz). NEE reduction is ``-NEE``
in dB (eq 2.51).
"""

from __future__ import annotations

import numpy as np

import dfid
from dfid import FirModel, benches, ident
from dfid.benches import SPRING, spring_identification_drive

NAMES = {
    "linear": "Purely linear",
    "piecewise_linear": "Piece-wise linear",
    "mild_cubic": "Mild cubic",
    "harsh_cubic": "Harsh cubic",
}
assert tuple(NAMES) == SPRING


def bench(name: str):
    """The rig, the thesis's LMS model of it and the service target."""
    rig = benches.BENCHES[name].make()
    drive = spring_identification_drive(fs=rig.fs)
    model = ident.lms(drive, rig.run(drive), 1000, fs=rig.fs, normalized=False, passes=100)
    return rig, model, benches.service_target(rig)


def transfer_function(rig):
    """The thesis's frequency-domain model (3.4.1-3.4.2): H1 from the identification drive
    (nperseg 4096) and a 3-zero, 3-pole discrete transfer function fitted to it."""
    drive = spring_identification_drive(fs=rig.fs)
    frf = ident.h1(drive, rig.run(drive), rig.fs, nperseg=4096)
    return ident.fit_tf(frf, 3, 3)


def lstsq_model(rig) -> FirModel:
    """The least-squares FIR of the same size from the same drive: what dfid uses instead."""
    drive = spring_identification_drive(fs=rig.fs)
    return ident.lstsq(drive, rig.run(drive), 1000, fs=rig.fs)


def through_inverse(inverse: FirModel, delay: int, target: np.ndarray) -> np.ndarray:
    """The drive a delayed inverse makes of the target from a zero drive: time ILC's first
    update at gain 1, ``(Ĝ⁻¹ * d)[k + Δ]``."""
    ilc = dfid.TimeILC(inverse, delay, gain=1.0)
    ilc.start(target, inverse.fs)
    return ilc.update(np.zeros((target.shape[0], inverse.n_outputs)), target, target)


def reduction_db(response: np.ndarray, target: np.ndarray) -> float:
    """NEE reduction (dB): how far below the target's energy the error's is."""
    e = np.asarray(response)[:, 0] - np.asarray(target)[:, 0]
    return float(-10 * np.log10(np.sum(e**2) / np.sum(np.asarray(target)[:, 0] ** 2)))


def max_error_mm(response: np.ndarray, target: np.ndarray) -> float:
    return float(1e3 * np.max(np.abs(np.asarray(response)[:, 0] - np.asarray(target)[:, 0])))


def add_bench_option(parser) -> None:
    """``--bench NAME`` (repeatable): the benches a table covers; by default all four."""
    parser.add_argument(
        "--bench", choices=list(NAMES), action="append", help="a bench (again for more; all)"
    )


def chosen(names: list[str] | None) -> dict[str, str]:
    """The chosen benches with their labels, in the thesis's order."""
    return {n: label for n, label in NAMES.items() if names is None or n in names}


def header(*columns: str) -> None:
    """Start a markdown table."""
    print("| " + " | ".join(columns) + " |")
    print("|" + "---|" * len(columns))


def row(*values: object) -> None:
    """One row of the table, printed as soon as it is known."""
    print("| " + " | ".join(_cell(v) for v in values) + " |", flush=True)


def _cell(v: object) -> str:
    if isinstance(v, float):
        return f"{v:.3g}" if abs(v) < 1 or abs(v) >= 1e4 else f"{v:.1f}"
    return str(v)
