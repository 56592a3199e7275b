"""A session's report: ``summary.md`` with the run and metric tables, and its figures
(NEE per run, largest error, time histories, PSDs, the model, and its FRF against the H1
estimate with coherence when the session kept its identification record)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from . import plot
from .session import Session

__all__ = ["write"]

_METRICS = (
    ("nee_db", "NEE (dB)", "{:.2f}"),
    ("spectral_nee_db", "spectral NEE (dB)", "{:.2f}"),
    ("rms_error", "RMS error", "{:.4g}"),
    ("peak_error", "peak error", "{:.4g}"),
    ("rms_ratio_db", "global RMS error (dB)", "{:+.2f}"),
    ("asd_max_db", "ASD max (dB)", "{:+.2f}"),
    ("asd_min_db", "ASD min (dB)", "{:+.2f}"),
    ("pseudo_damage_ratio", "pseudo-damage ratio", "{:.3f}"),
)


def _float(v) -> float:
    return float(v)  # the manifest spells non-finite values as strings ("inf")


def write(session: Session, out: str | Path) -> list[Path]:
    """Write ``summary.md`` and (with matplotlib) the figures of ``session`` into ``out``.

    Parameters
    ----------
    session : Session
    out : path
        Created if missing.

    Returns
    -------
    list of Path
        The files written.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    m = session.manifest
    names, units = m["outputs"]["names"], m["outputs"]["units"]
    runs = session.runs
    files: list[Path] = []
    lines = [
        f"# dfid session `{session.path.name}`",
        "",
        f"Status: **{m['status']}**. {m['message']}",
        "",
    ]
    if not runs:
        lines.append("No run completed yet.")
    else:
        best = session.best_run()
        final = runs[best]["metrics"]
        lines += [
            f"{len(runs)} rig runs, {sum(not r['accepted'] for r in runs)} rejected by a step "
            f"relaxation. The drive to play is run {best}'s (`dfid export {session.path}`).",
            "",
            "## Run " + str(best) + " against the target",
            "",
            "| metric | "
            + " | ".join(f"{n} ({u})" if u else n for n, u in zip(names, units, strict=True))
            + " |",
            "|---|" + "---|" * len(names),
        ]
        for key, label, fmt in _METRICS:
            values = [fmt.format(_float(v)) for v in final[key]]
            lines.append(f"| {label} | " + " | ".join(values) + " |")
        lines += [
            "",
            "## Runs",
            "",
            "| run | accepted | "
            + " | ".join(f"NEE {n} (dB)" for n in names)
            + " | pseudo-damage |",
            "|---|---|" + "---|" * len(names) + "---|",
        ]
        for r in runs:
            nee = " | ".join(f"{_float(v):.2f}" for v in r["metrics"]["nee_db"])
            pd = ", ".join(f"{_float(v):.3f}" for v in r["metrics"]["pseudo_damage_ratio"])
            lines.append(f"| {r['run']} | {'yes' if r['accepted'] else 'no'} | {nee} | {pd} |")
        if plot.available():
            files += _figures(session, out, best)
            lines += ["", "## Figures", ""] + [f"![{f.stem}]({f.name})" for f in files]
    summary = out / "summary.md"
    summary.write_text("\n".join(lines) + "\n")
    return [summary, *files]


def _figures(session: Session, out: Path, best: int) -> list[Path]:
    m = session.manifest
    names, units = m["outputs"]["names"], m["outputs"]["units"]
    fs = session.fs
    runs = session.runs
    nee = np.array([[_float(v) for v in r["metrics"]["nee_db"]] for r in runs])
    peak = np.array([[_float(v) for v in r["metrics"]["peak_error"]] for r in runs])
    accepted = np.array([r["accepted"] for r in runs])
    target = session.target().data
    last = session.load_run(best)
    figures = {
        "nee_per_run": plot.run_history(nee, accepted, names=names),
        "max_error": plot.max_error(peak, names=names, units=units),
        "time_histories": plot.channels(
            fs, target, last["response"], names=names, units=units, title=f"run {best}"
        ),
        "psd": plot.psd(
            fs,
            target,
            last["response"],
            last["drive"],
            names=names,
            units=units,
            drive_names=m["inputs"]["names"],
            drive_units=m["inputs"]["units"],
        ),
        "model": plot.impulse_response({"model": session.model()}),
    }
    recorded = session.identification()
    if recorded is not None:
        from .ident import h1

        drive, response = recorded
        frf = h1(drive, response, fs, nperseg=min(4096, drive.shape[0] // 8))
        figures["frf"] = plot.frf(
            {"model": session.model()},
            frf,
            output_names=names,
            input_names=m["inputs"]["names"],
            output_units=units,
            input_units=m["inputs"]["units"],
        )
    files = []
    for name, fig in figures.items():
        path = out / f"{name}.png"
        fig.savefig(path, dpi=110)
        files.append(path)
    return files
