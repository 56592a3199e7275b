"""The commands on what a campaign wrote: ``report``, ``export``."""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from .common import figures_hint


def report(args: argparse.Namespace) -> int:
    from ..campaign import Session, report

    if (Path(args.session) / "programme.json").exists():
        from ..campaign import play

        path = play.report(args.session, args.out)
        print(f"programme report written to {path}")
        return 0
    if (Path(args.session) / "sweep.json").exists():
        from ..campaign import study

        out = Path(args.out) if args.out else Path(args.session) / "report"
        files = study.write(args.session, out, html=args.html)
        if args.html:
            print(f"study report written to {files[0]} (one file, figures inside)")
        else:
            print(f"study report written to {out}/ ({len(files)} files)")
        figures_hint(files)
        return 0
    session = Session.open(args.session)
    out = Path(args.out) if args.out else session.path / "report"
    files = report.write(session, out, html=args.html)
    if args.html:
        print(f"report written to {files[0]} (one file, figures inside, nothing to fetch)")
    else:
        print(f"report written to {out}/ ({len(files)} files)")
    figures_hint(files)
    return 0


#: The worst NEE (dB) above which a run did not replicate its target: ``dfid export``
#: refuses its drive unless told ``--force``.
EXPORT_NEE_DB = -10.0


def export(args: argparse.Namespace) -> int:
    from .. import io
    from ..campaign import Session
    from ..exceptions import DriveLimitError

    session = Session.open(args.session)
    run = session.exportable_run() if args.run is None else args.run
    drive = session.drive(run)
    worst = session.verify_run(run)
    if worst > EXPORT_NEE_DB and not args.force:
        from ..exceptions import SessionError

        raise SessionError(
            f"run {run} did not replicate the target (worst NEE {worst:.1f} dB, above "
            f"{EXPORT_NEE_DB:g} dB): its drive was not exported. Pass --force to export it "
            "all the same"
        )
    for limits in session.limits():  # nothing over the rig's limits leaves dfid either
        broken = limits.violations(drive.data, drive.fs)
        if broken:
            raise DriveLimitError(
                f"run {run}'s drive breaks the session's drive limits and was not exported: "
                + "; ".join(map(str, broken[:3]))
            )
    ext = {
        "rpc3": ".drv",
        "wav": ".wav",
        "csv": ".csv",
        "npz": ".npz",
        "uff": ".uff",
        "tdms": ".tdms",
        "mdf": ".mf4",
        "netcdf": ".nc",
    }[args.format]
    out = Path(args.out) if args.out else session.path / f"drive{ext}"
    if out.is_dir() or (args.out or "").endswith(("/", os.sep)):  # a folder: the file goes in it
        out = out / f"drive{ext}"
    out.parent.mkdir(parents=True, exist_ok=True)
    if args.format == "rpc3":  # checked as written: 16-bit rounding can cross a limit
        from ..campaign.drive_file import write_rpc3_within

        write_rpc3_within(out, drive, session.limits())
    else:
        io.write(out, drive, format=args.format)
    print(f"run {run}'s drive ({drive.data.shape[0]} samples x {drive.n_channels}) -> {out}")
    return 0
