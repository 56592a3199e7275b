"""A session's report: ``summary.md`` with the campaign, the run and metric tables, and its
figures (NEE per run, largest error, the worst output's error with its worst seconds marked,
the drive against the limits, time histories, PSDs, the model, and its FRF against the H1
estimate with coherence when the session kept its identification record); or all of it as
one self-contained ``report.html`` (:mod:`dfid.page`)."""

from __future__ import annotations

import functools
from pathlib import Path

import numpy as np

from .. import plot
from ..io import atomic_write
from ..limits import intersect
from .build import IDENTIFY
from .dump import literal
from .session import Session
from .spec import default

__all__ = ["write"]

#: Coherence above which an H1 line is trusted (the report's band and faded lines).
COHERENCE = 0.75

_METRICS = (
    ("nee_db", "NEE (dB)", "{:.2f}"),
    ("spectral_nee_db", "spectral NEE (dB)", "{:.2f}"),
    ("rms_error", "RMS error", "{:.4g}"),
    ("peak_error", "peak error", "{:.4g}"),
    ("rms_ratio_db", "RMS level error (dB)", "{:+.2f}"),
    ("trac", "TRAC", "{:.4f}"),
    ("asd_max_db", "ASD max (dB)", "{:+.2f}"),
    ("asd_min_db", "ASD min (dB)", "{:+.2f}"),
    ("pseudo_damage_ratio", "pseudo-damage ratio", "{:.3f}"),
)


def _acceptance(run: dict) -> list[str]:
    """The run's MIL-STD-810H global errors, worst over frames, lines and SRS frequencies."""
    values = run.get("acceptance")
    if not values:
        return []
    rows = (
        ("global_rms_db", "global RMS error, 1 s frames"),
        ("global_asd_db", "global ASD error, Welch lines"),
        ("global_srs_db", "global SRS error, maximax, Q = 10"),
    )
    judged = run.get("judged", {})  # sessions written before it was recorded lack it
    units = {"global_rms_db": ("s", "{:.1f}"), "global_asd_db": ("Hz", "{:.3g}")}
    units["global_srs_db"] = units["global_asd_db"]

    def where(key: str) -> str:
        span = judged.get(key)
        if not span:
            return ""
        unit, fmt = units[key]
        return f" (judged over {fmt.format(span[0])}-{fmt.format(span[1])} {unit})"

    return [
        "Global errors (MIL-STD-810H Method 527.2 Annex C: each channel's dB error weighted "
        "by its share of the target's level), worst |dB| over the frames, lines and "
        "frequencies that hold 99.9 % of the target's squared level (the quietest, which "
        "hold the last 0.1 %, are left out):",
        "",
        *(f"- {label}: {_float(values[key]):.2f} dB{where(key)}" for key, label in rows),
        "",
    ]


def _float(v) -> float:
    return float(v)  # the manifest spells non-finite values as strings ("inf")


def _method_label(session: Session) -> str:
    from ..methods import METHODS

    name = session.manifest["config"].get("method", {}).get("name")
    return getattr(METHODS.get(name), "name", name or "this session")


def _models(session: Session) -> dict:
    """The session's model, labelled by how it was identified, and those compared with it."""
    spec = session.manifest["config"].get("model", {})
    how = None if "file" in spec else spec.get("identify", default("model", "identify"))
    label = f"{IDENTIFY[how]} (the model)" if how in IDENTIFY else "the model"
    return {label: session.model(), **session.compared()}


def _nee_curve(session: Session) -> np.ndarray:
    """The worst output's NEE per run (dB)."""
    return np.array([max(_float(v) for v in r["metrics"]["nee_db"]) for r in session.runs])


def write(session: Session, out: str | Path, *, html: bool = False) -> list[Path]:
    """Write ``summary.md`` and (with matplotlib) the figures of ``session`` into ``out``;
    with ``html``, ``report.html`` instead: the same report as one self-contained page
    (:mod:`dfid.page`), its figures inline.

    Sections: how the campaign ended; the campaign as its file gave it; the replication,
    NEE per run beside the sessions listed for comparison; the best run's metrics; the
    identification (the models' NEE on the identification record and, where the target's
    exact drive is known, on the target, the LMS passes, the H1 coherent band); every run.

    Parameters
    ----------
    session : Session
    out : path
        Created if missing.
    html : bool

    Returns
    -------
    list of Path
        The files written, ``summary.md`` (or ``report.html``) first.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    lines = _summary(session)
    figures = _figures(session) if plot.available() else {}
    if figures:
        lines += ["## Figures", ""] + [f"![{name}]({name}.png)" for name in figures]
    else:
        lines += ["No figures: `pip install 'dfid[plot]'` and run `dfid report` again."]
    if html:
        from .. import page

        path = out / "report.html"
        text = page.render(f"dfid session {session.path.name}", lines, figures)
        atomic_write(path, text.encode())
        return [path]
    files = []
    for name, fig in figures.items():
        path = out / f"{name}.png"
        atomic_write(path, functools.partial(fig.savefig, dpi=110, format="png"))
        files.append(path)
    summary = out / "summary.md"
    atomic_write(summary, ("\n".join(lines) + "\n").encode())
    return [summary, *files]


def _summary(session: Session) -> list[str]:
    """The report's text, in markdown, up to its figures."""
    m = session.manifest
    names, units = m["outputs"]["names"], m["outputs"]["units"]
    runs = session.runs
    lines = [
        f"# dfid session `{session.path.name}`",
        "",
        f"Status: **{m['status']}**: {m['message']}",
        "",
    ]
    lines += _campaign(m.get("config") or {})
    for a in m.get("amendments", []):
        tables = ", ".join(f"[{t}]" for t in a["after"])
        lines += [f"From run {a['at_run']} on ({a['time']}), a new configuration changed {tables}."]
    if not runs:
        lines.append("No run completed yet.")
    else:
        best = session.best_run()
        final = runs[best]["metrics"]
        clipped = [r["run"] for r in runs if r.get("clipped")]
        clip_note = (
            f" Runs clipped to the drive limits: {', '.join(map(str, clipped))}." if clipped else ""
        )
        again = [r for r in runs if r.get("gate")]
        if again:
            told = ", ".join(
                f"{r['run']} ({r['gate']['retries']}x: {r['gate']['failed'][0][0]})" for r in again
            )
            clip_note += f" Runs measured again after failing the measurement gate: {told}."
        beyond = next((r["reach"] for r in runs if r.get("reach")), None)
        if beyond:
            clip_note += (
                " Before run 1 the model said the target is beyond the drive limits ("
                + "; ".join(beyond[:3])
                + (f"; and {len(beyond) - 3} more" if len(beyond) > 3 else "")
                + "): its runs could only fall short of it."
            )
        for kind, label in (("warnings", "over a response warning level"), ("aborts", "aborted")):
            flagged = [
                str(r["run"]) for r in runs if any(ev[kind] for ev in r.get("response_events", []))
            ]
            if flagged:
                clip_note += f" Runs {label}: {', '.join(flagged)}."
        lines += [
            f"{len(runs)} rig runs, {sum(not r['accepted'] for r in runs)} rejected by a step "
            f"relaxation. The drive to play is run {best}'s (`dfid export {session.path}`)."
            + clip_note,
            "",
        ]
        lines += _replication(session)
        lines += [
            "## Run " + str(best) + " against the target",
            "",
            "| metric | "
            + " | ".join(f"{n} ({u})" if u else n for n, u in zip(names, units, strict=True))
            + " |",
            "|---|" + "---|" * len(names),
        ]
        for key, label, fmt in _METRICS:
            if key in final:  # sessions written before a metric existed lack it
                values = [fmt.format(_float(v)) for v in final[key]]
                lines.append(f"| {label} | " + " | ".join(values) + " |")
        lines.append("")
        lines += _acceptance(runs[best])
    lines += _identification(session)
    if runs:
        ramped = any(r.get("level", 1.0) != 1.0 for r in runs)
        lines += ["## Runs", ""]
        if ramped:
            lines += ["NEE and pseudo-damage of a ramp run are against its level's target.", ""]
        lines += _runs(runs, names, ramped)
    return lines


#: The acceptance metrics of the runs' table: the worst channel's TRAC, and the global errors.
_PER_RUN = (
    ("TRAC (worst)", lambda r: min(map(_float, r["metrics"].get("trac", [])), default=None)),
    *(
        (f"global {what} (dB)", lambda r, k=key: r.get("acceptance", {}).get(k))
        for what, key in (
            ("RMS", "global_rms_db"),
            ("ASD", "global_asd_db"),
            ("SRS", "global_srs_db"),
        )
    ),
)


def _runs(runs: list[dict], names: list[str], ramped: bool) -> list[str]:
    """Every run: accepted, clipped, measured again after failing the gate, NEE per output, the
    acceptance metrics (a column none of the runs has is left out)."""
    extra = [(label, get) for label, get in _PER_RUN if any(get(r) is not None for r in runs)]
    gated = any(r.get("gate") for r in runs)
    head = ["run", "accepted", "clipped", *(["measured again"] if gated else [])]
    head += (["level"] if ramped else []) + [f"NEE {n} (dB)" for n in names]
    head += ["pseudo-damage", *(label for label, _ in extra)]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in runs:
        cells = [str(r["run"]), "yes" if r["accepted"] else "no", "yes" if r.get("clipped") else ""]
        cells += [str((r.get("gate") or {}).get("retries") or "")] if gated else []
        cells += [f"{r.get('level', 1.0):g}"] if ramped else []
        cells += [f"{_float(v):.2f}" for v in r["metrics"]["nee_db"]]
        cells.append(", ".join(f"{_float(v):.3f}" for v in r["metrics"]["pseudo_damage_ratio"]))
        for _, get in extra:
            value = get(r)
            shown = value is not None and np.isfinite(_float(value))
            cells.append(f"{_float(value):.2f}" if shown else "")
        lines.append("| " + " | ".join(cells) + " |")
    return [*lines, ""]


def _replication(session: Session) -> list[str]:
    curves = {_method_label(session): _nee_curve(session)}
    for label, other in session.comparisons().items():
        if other.runs:
            curves[label] = _nee_curve(other)
    longest = max(c.size for c in curves.values())
    picks = [i for i in (1, 2, 3, 5, 10) if i < longest]  # no column no method reached
    lines = [
        "## Replication (worst output's NEE in dB per rig run; run 0 plays zeros)",
        "",
        "| method | " + " | ".join(f"run {i}" for i in picks) + " | last | runs |",
        "|---|" + "---|" * (len(picks) + 2),
    ]
    for label, curve in curves.items():
        cells = " | ".join(f"{curve[i]:.1f}" if i < curve.size else "" for i in picks)
        lines.append(f"| {label} | {cells} | {curve[-1]:.1f} | {curve.size - 1} |")
    return [*lines, ""]


def _identification(session: Session) -> list[str]:
    recorded = session.identification()
    if recorded is None:
        return []
    from ..benches import BENCHES
    from ..ident import h1
    from ..metrics import nee_db

    drive, response = recorded
    fs = session.fs
    models = _models(session)
    config = session.manifest["config"]
    spec = config.get("model", {})
    how = IDENTIFY[spec.get("identify", default("model", "identify"))]
    bench = BENCHES.get(config.get("rig", {}).get("bench", ""))
    what = bench.identification if bench is not None and "drive" not in spec else "the drive given"
    target = session.target().data
    exact = session.target_drive()
    lines = [
        "## Identification",
        "",
        f"Drive: {drive.shape[0] / fs:g} s of {what}. The model: "
        f"{session.model().n_taps}-tap FIR by {how}"
        + (f"; beside it, by {', '.join(session.compared())}." if len(models) > 1 else "."),
        "",
        "Model output NEE (dB, thesis eq 2.51, worst output):",
        "",
        "| model | identification record |"
        + (" target (exact drive) |" if exact is not None else ""),
        "|---|---|" + ("---|" if exact is not None else ""),
    ]
    for label, model in models.items():
        row = f"| {label} | {np.max(nee_db(response - model.simulate(drive), response)):.1f} |"
        if exact is not None:
            row += f" {np.max(nee_db(target - model.simulate(exact), target)):.1f} |"
        lines.append(row)
    lms = next((mod for mod in models.values() if mod.nee_history is not None), None)
    if lms is not None:
        passes = lms.nee_history.shape[0]
        picks = sorted({0, 9, 49, passes - 1} & set(range(passes)))
        frozen = 10 * np.log10(np.max(lms.nee_history, axis=1))
        prior = 10 * np.log10(np.max(lms.prior_nee_history, axis=1))
        lines += [
            "",
            "LMS NEE by pass (dB):",
            "",
            "| pass | " + " | ".join(str(p + 1) for p in picks) + " |",
            "|---|" + "---|" * len(picks),
            "| frozen model | " + " | ".join(f"{frozen[p]:.1f}" for p in picks) + " |",
            "| a-priori output | " + " | ".join(f"{prior[p]:.1f}" for p in picks) + " |",
            "",
            "The a-priori output is what the adapting weights predict one sample ahead; on a "
            "nonlinear rig it is far better than any frozen linear model, because the weights "
            "track the local stiffness.",
        ]
    frf = h1(drive, response, fs, nperseg=_nperseg(drive))
    coherent = frf.freqs[frf.coherent(COHERENCE)]
    band = f"{coherent.min():.1f}-{coherent.max():.1f} Hz" if coherent.size else "none"
    lines += ["", f"H1 coherence above {COHERENCE}: {band}.", ""]
    return lines


def _nperseg(drive: np.ndarray) -> int:
    """The identification record's Welch segment: 4096 samples, or an eighth of it."""
    return min(4096, drive.shape[0] // 8)


def _excited_band(drive: np.ndarray, fs: float) -> tuple[float, float]:
    """Where the identification drive's PSD (the largest input's) is within 40 dB of its
    peak, in Hz."""
    from ..metrics import welch

    f, p = welch(drive, fs, _nperseg(drive))
    level = p.max(axis=1)
    live = np.flatnonzero(level >= 1e-4 * level.max())
    return float(max(f[live[0]], f[1])), float(f[live[-1]])


def _figures(session: Session) -> dict:
    """The report's figures by name (matplotlib figures)."""
    m = session.manifest
    names, units = m["outputs"]["names"], m["outputs"]["units"]
    in_names, in_units = m["inputs"]["names"], m["inputs"]["units"]
    fs = session.fs
    runs = session.runs
    target = session.target().data
    figures = {}
    if runs:
        best = session.best_run()
        nee = np.array([[_float(v) for v in r["metrics"]["nee_db"]] for r in runs])
        peak = np.array([[_float(v) for v in r["metrics"]["peak_error"]] for r in runs])
        accepted = np.array([r["accepted"] for r in runs])
        last = session.load_run(best)
        figures["nee_per_run"] = plot.run_history(nee, accepted, names=names)
        others = {k: v for k, v in session.comparisons().items() if v.runs}
        if others:
            worst = int(np.argmax(np.sum(target**2, axis=0)))  # the channel with most energy
            compared = {_method_label(session): (_nee_curve(session), last["response"][:, worst])}
            for label, o in others.items():
                response = o.load_run(o.best_run(), error=False)["response"]
                compared[label] = (_nee_curve(o), response[:, worst])
            figures["replication"] = plot.comparison(
                fs,
                target[:, worst],
                compared,
                unit=units[worst],
                title=f"Replication of the target's {names[worst]}: NEE per run and final errors",
            )
        figures["max_error"] = plot.max_error(peak, names=names, units=units)
        worst = int(np.argmax(nee[best]))
        figures["error_events"] = plot.error_events(
            fs,
            last["error"][:, worst],
            name=names[worst],
            unit=units[worst],
            title=f"run {best}: the worst output's error, its worst seconds marked",
        )
        joined = intersect(*session.limits(), channels=len(in_names))
        figures["drive_limits"] = plot.drive_limits(
            fs,
            last["drive"],
            joined,
            names=in_names,
            units=in_units,
            title=f"run {best}'s drive against the limits (dashed), the samples at one marked",
        )
        figures["time_histories"] = plot.channels(
            fs, target, last["response"], names=names, units=units, title=f"run {best}"
        )
        figures["psd"] = plot.psd(
            fs,
            target,
            last["response"],
            last["drive"],
            names=names,
            units=units,
            drive_names=in_names,
            drive_units=in_units,
        )
    models = _models(session)
    figures["impulse_response"] = plot.impulse_response(
        models,
        output_names=names,
        input_names=in_names,
        output_units=units,
        input_units=in_units,
    )
    recorded = session.identification()
    if recorded is not None:
        from ..ident import h1

        drive, response = recorded
        frf = h1(drive, response, fs, nperseg=_nperseg(drive))
        band = _excited_band(drive, fs)
        figures["frf"] = plot.frf(
            models,
            frf,
            fmax=min(fs / 2, 2 * band[1]),
            excited=band,
            output_names=names,
            input_names=in_names,
            output_units=units,
            input_units=in_units,
            coherence_min=COHERENCE,
        )
        lms = {k: v for k, v in models.items() if v.nee_history is not None}
        for label, model in lms.items():
            figures["lms_passes"] = plot.nee_history(
                {
                    "frozen model after the pass": 10 * np.log10(model.nee_history.max(axis=1)),
                    "a-priori output during the pass": 10
                    * np.log10(model.prior_nee_history.max(axis=1)),
                },
                title=f"{label} identification: worst output's NEE per pass",
            )
        exact = session.target_drive()
        if exact is not None:
            figures["validation"] = plot.time_histories(
                fs,
                target[:, 0],
                {label: mod.simulate(exact)[:, 0] for label, mod in models.items()},
                unit=units[0],
                title=f"Models driven by the target's exact drive ({names[0]})",
            )
    return figures


def _campaign(config: dict) -> list[str]:
    """The campaign as its file gave it: a row per key of each table (none for a session
    made from the API, which has no campaign file)."""
    if not config:
        return []
    lines = ["## The campaign", "", "| table | key | value |", "|---|---|---|"]
    for table, spec in config.items():
        for key, value in _flat(spec):
            lines.append(f"| [{table}] | {key} | `{_cell(literal(value))}` |")
    return [*lines, ""]


def _flat(spec: dict, prefix: str = ""):
    for key, value in spec.items():
        if isinstance(value, dict):
            yield from _flat(value, f"{prefix}{key}.")
        else:
            yield f"{prefix}{key}", value


def _cell(text: str) -> str:
    text = text.replace("|", "/").replace("`", "'")
    return text if len(text) <= 80 else text[:77] + "..."
