"""The README's main job: replicate a service target on a thesis bench end to end and write
a report folder.

Identification: play a white-pink identification drive (thesis Fig 3.5) on the bench, fit
1000-tap FIR models by LMS and by least squares, check them against an H1 estimate, and
validate them on the drive that produces the service target (thesis Fig 3.4). Replication:
iterate drives for the service target with Newton ILC (refined from the runs) and, for
comparison, the thesis's PT-Fx-LMS, within the bench's drive limits.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import benches, ident, metrics, plot, signals
from .limits import DriveLimits
from .methods import NewtonILC, PTFxLMS
from .replicate import replicate

__all__ = ["BENCHES", "DemoResult", "identification_drive", "run"]

#: Fraction of the eq 2.28 step bound: small, since many passes trade speed for misadjustment.
LMS_SAFETY = 0.1

BENCHES = {
    "linear": benches.linear,
    "piecewise_linear": benches.piecewise_linear,
    "mild_cubic": benches.mild_cubic,
    "harsh_cubic": benches.harsh_cubic,
}


def identification_drive(fs: float, seconds: float = 25.0, seed: int = 7) -> np.ndarray:
    """White-pink force (flat to 5 Hz, -20 dB/decade to 150 Hz), 3 kN RMS about a -5 kN
    preload so the spring works in compression as in service, tapered over 0.5 s."""
    x = signals.white_pink_noise(seconds, fs, rms=3000.0, seed=seed) - 5000.0
    return signals.taper(x, fs, 0.5)


@dataclass
class DemoResult:
    """What the demo measured; ``summary`` is the markdown it wrote."""

    bench: str
    lms_pass_nee_db: np.ndarray
    lms_prior_nee_db: np.ndarray
    replication_nee_db: dict[str, np.ndarray]
    nee_db: dict[str, dict[str, float]]
    seconds: dict[str, float]
    files: list[Path] = field(default_factory=list)
    summary: str = ""


def run(
    bench: str = "mild_cubic",
    out: str | Path = "dfid-report",
    *,
    taps: int = 1000,
    passes: int = 100,
    seed: int = 7,
    newton_runs: int = 10,
    pt_runs: int = 30,
    methods: Sequence[str] = ("newton", "pt"),
    progress: bool = False,
) -> DemoResult:
    """Identify ``bench`` and write ``summary.md`` (and PNG figures with matplotlib) to ``out``.

    Parameters
    ----------
    bench : {"linear", "piecewise_linear", "mild_cubic", "harsh_cubic"}
    out : path
        Report folder, created if missing.
    taps : int
        FIR length.
    passes : int
        LMS passes over the identification record.
    seed : int
        Seeds the identification drive and the service target.
    newton_runs, pt_runs : int
        Rig runs after the first (zero-drive) one for each replication method.
    methods : sequence of {"newton", "pt"}
        The replication methods to run: Newton ILC (with model refinement) and the thesis's
        PT-Fx-LMS.
    progress : bool
        Print each stage as it starts.
    """
    from .exceptions import ParameterError

    if bench not in BENCHES:
        raise ParameterError(f"unknown bench {bench!r}; choose one of {', '.join(BENCHES)}")
    methods = tuple(methods)
    if not methods or set(methods) - {"newton", "pt"}:
        raise ParameterError(f"methods must be among 'newton' and 'pt', got {methods}")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    say = print if progress else (lambda *_a, **_k: None)
    rig = BENCHES[bench]()
    fs = rig.fs
    seconds: dict[str, float] = {}

    def timed(name, f, *a, **k):
        say(f"[dfid demo] {name} ...", flush=True)
        t0 = time.perf_counter()
        r = f(*a, **k)
        seconds[name] = time.perf_counter() - t0
        return r

    drive = identification_drive(fs, seed=seed)
    response = timed("identification run", rig.run, drive)
    lms_model = timed(
        f"LMS, {passes} passes",
        ident.lms,
        drive,
        response,
        taps,
        fs=fs,
        passes=passes,
        safety=LMS_SAFETY,
    )
    ls_model = timed("least squares", ident.lstsq, drive, response, taps, fs=fs)
    frf = timed("H1 estimate", ident.h1, drive, response, fs, nperseg=4096)
    target, target_drive = timed(
        "service target", benches.service_target, rig, seed=seed, return_drive=True
    )
    models = {"LMS": lms_model, "least squares": ls_model}
    nee_db = {
        label: {
            "identification record": float(
                metrics.nee_db(response - m.simulate(drive), response)[0]
            ),
            "service target": float(metrics.nee_db(target - m.simulate(target_drive), target)[0]),
        }
        for label, m in models.items()
    }
    lms_curve = 10 * np.log10(lms_model.nee_history[:, 0])
    prior_curve = 10 * np.log10(lms_model.prior_nee_history[:, 0])
    # A force actuator of the bench's size: ±40 kN, 4 MN/s.
    limits = DriveLimits(min=-40e3, max=40e3, max_rate=4e6)
    runs = {}
    if "newton" in methods:
        runs["Newton ILC"] = timed(
            "replication, Newton ILC",
            replicate,
            rig,
            target,
            NewtonILC(ls_model, refine=True),
            iterations=newton_runs + 1,
            tol_db=-80.0,
            limits=limits,
        )
    if "pt" in methods:
        runs["PT-Fx-LMS"] = timed(
            "replication, PT-Fx-LMS",
            replicate,
            rig,
            target,
            PTFxLMS(ls_model),
            iterations=pt_runs + 1,
            limits=limits,
        )
    curves = {label: r.nee_db[:, 0] for label, r in runs.items()}
    result = DemoResult(bench, lms_curve, prior_curve, curves, nee_db, seconds)

    if plot.available():
        figures = {
            "lms_passes.png": plot.nee_history(
                {
                    "frozen model after the pass": lms_curve,
                    "a-priori output during the pass": prior_curve,
                },
                title=f"LMS identification of the {bench} bench",
            ),
            "frf.png": plot.frf(
                models,
                frf,
                fmax=50.0,
                output_names=rig.output_names,
                input_names=rig.input_names,
                output_units=rig.output_units,
                input_units=rig.input_units,
            ),
            "impulse_response.png": plot.impulse_response(models),
            "replication_nee.png": plot.nee_history(
                curves,
                title=f"Replication of the service target on the {bench} bench",
                xlabel="rig run",
                start=0,
            ),
            "replication.png": plot.time_histories(
                fs,
                target[:, 0],
                {f"{label}, run {r.runs - 1}": r.response[:, 0] for label, r in runs.items()},
                unit="m",
                title="Target and the final responses",
            ),
            "validation.png": plot.time_histories(
                fs,
                target[:, 0],
                {label: m.simulate(target_drive)[:, 0] for label, m in models.items()},
                unit="m",
                title="Models driven by the service target's exact drive",
            ),
        }
        for name, fig in figures.items():
            fig.savefig(out / name, dpi=110)
            result.files.append(out / name)

    result.summary = _summary(result, rig, taps, passes, frf)
    path = out / "summary.md"
    path.write_text(result.summary)
    result.files.insert(0, path)
    return result


def _summary(r: DemoResult, rig, taps: int, passes: int, frf: ident.Frf) -> str:
    coherent = frf.freqs[frf.coherent(0.75)]
    band = f"{coherent.min():.1f}-{coherent.max():.1f} Hz" if coherent.size else "none"
    picks = sorted({0, 9, 49, passes - 1} & set(range(passes)))
    lines = [
        f"# dfid report: {r.bench} bench",
        "",
        "## Replication of the service target (NEE in dB per rig run; run 0 plays zeros)",
        "",
        "| method | " + " | ".join(f"run {i}" for i in (1, 2, 3, 5, 10)) + " | last | runs |",
        "|---|" + "---|" * 7,
    ]
    for label, curve in r.replication_nee_db.items():
        cells = " | ".join(f"{curve[i]:.1f}" if i < curve.size else "" for i in (1, 2, 3, 5, 10))
        lines.append(f"| {label} | {cells} | {curve[-1]:.1f} | {curve.size - 1} |")
    lines += [
        "",
        "## Identification",
        "",
        f"Rig: {rig!r}. Drive: 25 s white-pink force, 3 kN RMS about -5 kN. "
        f"Models: {taps}-tap FIR by LMS ({passes} passes, step {LMS_SAFETY} × the eq 2.28 bound) "
        "and by least squares.",
        "",
        "### Model output NEE (dB, thesis eq 2.51)",
        "",
        "| model | identification record | service target (exact drive) |",
        "|---|---|---|",
    ]
    for label, v in r.nee_db.items():
        lines.append(f"| {label} | {v['identification record']:.1f} | {v['service target']:.1f} |")
    lines += [
        "",
        "### LMS NEE by pass (dB)",
        "",
        "| pass | " + " | ".join(str(p + 1) for p in picks) + " |",
        "|---|" + "---|" * len(picks),
        "| frozen model | " + " | ".join(f"{r.lms_pass_nee_db[p]:.1f}" for p in picks) + " |",
        "| a-priori output | " + " | ".join(f"{r.lms_prior_nee_db[p]:.1f}" for p in picks) + " |",
        "",
        "The a-priori output is what the adapting weights predict one sample ahead; on a "
        "nonlinear bench it is far better than any frozen linear model, because the weights "
        "track the local stiffness.",
        "",
        f"H1 coherence above 0.75: {band}.",
        "",
        "## Time (s)",
        "",
        "| stage | seconds |",
        "|---|---|",
        *(f"| {k} | {v:.3f} |" for k, v in r.seconds.items()),
        "",
    ]
    if len(r.files):
        lines += ["## Figures", "", *(f"![{p.stem}]({p.name})" for p in r.files), ""]
    return "\n".join(lines)
