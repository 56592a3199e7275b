"""The ``dfid`` command line: ``demo``, ``replicate``, ``resume``, ``sweep``, ``report``,
``export``."""

from __future__ import annotations

import argparse
import os
import sys
import warnings
from pathlib import Path

__all__ = ["main"]


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """A warning at the command line: one line, no source excerpt."""
    print(f"dfid: warning: {message}", file=sys.stderr, flush=True)


def _say(args: argparse.Namespace, text: str) -> None:
    if not getattr(args, "quiet", False):
        print(f"dfid: {text}", file=sys.stderr, flush=True)


def _demo(args: argparse.Namespace) -> int:
    from .campaign import demo

    files = demo.run(
        args.bench,
        args.out,
        taps=args.taps,
        passes=args.passes,
        seed=args.seed,
        newton_runs=args.newton_runs,
        pt_runs=args.pt_runs,
        methods=("newton", "pt") if args.method == "both" else (args.method,),
        progress=True if args.verbose else None,
        say=lambda text: _say(args, text),
    )
    sections = files[0].read_text().split("\n## ")
    shown = next((x for x in sections if x.startswith("Replication")), sections[1])
    print(shown.split("\n", 1)[1].strip())  # the replication's table
    print(f"session in {args.out}/; report in {files[0].parent}/ ({len(files)} files)")
    _figures_hint(files)
    return 0


def _figures_hint(files: list) -> None:
    from . import plot

    if not plot.available():
        print("dfid: the report has no figures: pip install 'dfid[plot]' to get them")


def _campaign(session, config, args: argparse.Namespace, built=None) -> int:
    """Run (or go on with) ``session`` as ``config`` describes; print how it ended."""
    from . import campaign

    if session.runs:
        _say(args, f"resuming {session.path} after {len(session.runs)} recorded runs (replaying)")

    def notice() -> None:
        print("\ndfid: stopping after this run; Ctrl-C again to stop now", file=sys.stderr)

    with campaign.stop_on_interrupt(notice) as requested:
        result = campaign.go(
            session,
            config,
            built=built,
            iterations=args.iterations,
            progress=False if args.quiet else None,
            verbose=args.verbose,
            stop_requested=requested,
        )
    best = session.best_run()
    nee = ", ".join(f"{float(v):.2f}" for v in session.runs[best]["metrics"]["nee_db"])
    clipped = sum(r.get("clipped", False) for r in session.runs)
    note = f"; {clipped} runs clipped to the limits" if clipped else ""
    stopped = result.status == 3 and requested
    how = f"stopped on Ctrl-C after run {len(session.runs) - 1}" if stopped else result.message
    print(f"{how}; best run {best}: NEE [{nee}] dB{note}; session in {session.path}")
    if result.status == 3:
        print(f"go on with: dfid resume {session.path}")
        return 130
    if result.status == 4:
        print(
            "the campaign aborted on a response limit; every run is kept. Raise the level in "
            f"[response_limits] of a copy of the TOML, then: dfid resume {session.path} "
            "--config COPY"
        )
        return 3
    return 0


def _replicate(args: argparse.Namespace) -> int:
    from . import campaign

    path = Path(args.config)
    config = campaign.load(path)
    folder = (
        Path(args.session)
        if args.session
        else path.with_suffix("").with_name(path.stem + "-session")
    )
    _say(args, "building the rig and target, then identifying the model")
    try:
        session, built = campaign.start(
            config, folder, path.read_text(), progress=not args.quiet, say=lambda t: _say(args, t)
        )
    except KeyboardInterrupt:
        print(
            "dfid: interrupted before the first run: nothing was kept (run the same command "
            "again to start over)",
            file=sys.stderr,
        )
        return 130
    _say(args, f"rig: {built.rig!r}")
    if args.watch is None:
        return _campaign(session, config, args, built)
    with _watching(args, session.path, args.watch):
        return _campaign(session, config, args, built)


def _watching(args: argparse.Namespace, folder: Path, port: int):
    """The live page of ``folder`` on this machine, served while the campaign runs."""
    from .campaign.watch import Watch

    watch = Watch(folder, port=port)
    _say(args, f"watch the runs at {watch.url} (while the campaign runs)")
    return watch


def _watch(args: argparse.Namespace) -> int:
    from .campaign.watch import serve

    serve(args.session, host=args.host, port=args.port)
    return 0


def _resume(args: argparse.Namespace) -> int:
    from . import campaign
    from .campaign import Session

    session = Session.open(args.session)
    if args.config:
        config = campaign.load(args.config)
        changed = campaign.amend(session, config, Path(args.config).read_text())
        what = ", ".join(f"[{t}]" for t in changed) if changed else "nothing"
        _say(args, f"{args.config} changes {what} from run {len(session.runs)} on")
    else:
        config = campaign.resume_config(session)
        factory = getattr(config.rig, "factory", None)
        if factory and not args.allow_factory:
            from .exceptions import SessionError

            raise SessionError(
                f"{session.path}'s rig is built by code ({factory!r}, imported from "
                f"{session.manifest.get('config_dir')}): resuming would import and run it, and "
                "a session folder can name any code. Resume only a session you trust: "
                "--allow-factory, or --config with your own TOML"
            )
    return _campaign(session, config, args)


def _sweep(args: argparse.Namespace) -> int:
    from .campaign import sweep as sweeps

    path = Path(args.sweep)
    if args.scheduler and args.workers is not None:
        raise sweeps.SweepError(
            "--workers sizes the local cluster; a scheduler's cluster has the workers it has"
        )
    sweep = sweeps.load(path)
    out = Path(args.out) if args.out else path.with_suffix("").with_name(path.stem + "-sweep")
    _say(args, f"{len(sweep.points)} points, every one checked; results in {out}/")
    rows = sweeps.run(
        sweep,
        out,
        scheduler=args.scheduler,
        workers=args.workers,
        progress=False if args.quiet else None,
        verbose=args.verbose,
        say=lambda text: _say(args, text),
    )
    counts: dict[str, int] = {}
    for row in rows:
        counts[row["status"]] = counts.get(row["status"], 0) + 1
    told = ", ".join(f"{n} {status}" for status, n in sorted(counts.items()))
    print(f"{len(rows)} points: {told}; results in {out / 'results.csv'}; dfid report {out}")
    unended = sum(n for status, n in counts.items() if status not in sweeps.ENDED)
    if unended:
        print(f"{unended} points did not finish; run the same command again to go on with them")
        return 130 if "stopped" in counts or "not started" in counts else 3
    return 0


def _report(args: argparse.Namespace) -> int:
    from .campaign import Session, report

    if (Path(args.session) / "sweep.json").exists():
        from .campaign import study

        out = Path(args.out) if args.out else Path(args.session) / "report"
        files = study.write(args.session, out, html=args.html)
        if args.html:
            print(f"study report written to {files[0]} (one file, figures inside)")
        else:
            print(f"study report written to {out}/ ({len(files)} files)")
        _figures_hint(files)
        return 0
    session = Session.open(args.session)
    out = Path(args.out) if args.out else session.path / "report"
    files = report.write(session, out, html=args.html)
    if args.html:
        print(f"report written to {files[0]} (one file, figures inside, nothing to fetch)")
    else:
        print(f"report written to {out}/ ({len(files)} files)")
    _figures_hint(files)
    return 0


#: The worst NEE (dB) above which a run did not replicate its target: ``dfid export``
#: refuses its drive unless told ``--force``.
EXPORT_NEE_DB = -10.0


def _export(args: argparse.Namespace) -> int:
    from . import io
    from .campaign import Session
    from .exceptions import DriveLimitError

    session = Session.open(args.session)
    run = session.exportable_run() if args.run is None else args.run
    drive = session.drive(run)
    worst = session.verify_run(run)
    if worst > EXPORT_NEE_DB and not args.force:
        from .exceptions import SessionError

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
    io.write(out, drive, format=args.format)
    print(f"run {run}'s drive ({drive.data.shape[0]} samples x {drive.n_channels}) -> {out}")
    return 0


def _examples(lines: str) -> str:
    """A help page's examples section."""
    return "examples:\n" + "\n".join(f"  {line}" for line in lines.splitlines())


def main(argv: list[str] | None = None) -> int:
    """Run the ``dfid`` command; returns the exit status.

    Parameters
    ----------
    argv : list of str, optional
        Default ``sys.argv[1:]``.
    """
    from . import __version__
    from .benches import BENCHES
    from .campaign.watch import DEFAULT_PORT, LOOPBACK
    from .exceptions import DfidError

    parser = argparse.ArgumentParser(
        prog="dfid",
        description="Drive file identification for test rigs.",
        epilog=_examples(
            "dfid demo                                    # the thesis bench end to end\n"
            "dfid replicate campaign.toml                 # identify, iterate, record\n"
            "dfid resume campaign-session                 # after Ctrl-C, a crash or a kill\n"
            "dfid report campaign-session                 # summary.md and figures\n"
            "dfid watch campaign-session                  # a live page of the runs\n"
            "dfid export campaign-session --out road.drv  # the drive for the controller\n"
            "dfid sweep study.toml --out study            # a grid of campaigns on dask\n"
            "dfid COMMAND --help                          # a command's options"
        ),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"dfid {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)

    demo = sub.add_parser(
        "demo",
        help="identify a thesis bench, replicate its service target, write a report",
        epilog=_examples(
            "dfid demo                            # the mild cubic, report in dfid-report/report/\n"
            "dfid demo --bench linear --method newton --out lin"
        ),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    serviced = sorted(name for name, bench in BENCHES.items() if bench.service)
    demo.add_argument("--bench", default="mild_cubic", choices=serviced)
    demo.add_argument(
        "--out", default="dfid-report", help="session folder, report in OUT/report (dfid-report)"
    )
    demo.add_argument("--taps", type=int, help="FIR length (default: demo.toml's, 1000)")
    demo.add_argument("--passes", type=int, help="LMS passes (default: demo.toml's, 100)")
    demo.add_argument("--seed", type=int, help="seed of the drive and target (default 7)")
    demo.add_argument("--newton-runs", type=int, default=10, help="Newton ILC rig runs")
    demo.add_argument("--pt-runs", type=int, default=30, help="PT-Fx-LMS rig runs")
    demo.add_argument(
        "--method",
        choices=("both", "newton", "pt"),
        default="both",
        help="replicate with Newton ILC, the thesis's PT-Fx-LMS, or both (default)",
    )
    demo.add_argument("-q", "--quiet", action="store_true", help="no stage messages")
    demo.add_argument("-v", "--verbose", action="store_true", help="progress bars even off a tty")
    demo.set_defaults(func=_demo)

    rep = sub.add_parser(
        "replicate",
        help="start a replication campaign from a TOML config",
        epilog=_examples(
            "dfid replicate campaign.toml                      # session in campaign-session/\n"
            "dfid replicate campaign.toml --iterations 3 -v   # a short try, a line per run\n"
            "dfid replicate campaign.toml --session runs/road1"
        ),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    rep.add_argument("config", help="the campaign's TOML file (see docs/config.md)")
    rep.add_argument("--session", help="session folder (default: CONFIG-session beside it)")
    rep.add_argument("--iterations", type=int, help="override [run] iterations")
    rep.add_argument("-q", "--quiet", action="store_true", help="no progress, no messages")
    rep.add_argument("-v", "--verbose", action="store_true", help="a line per run off a terminal")
    rep.add_argument(
        "--watch",
        nargs="?",
        type=int,
        const=DEFAULT_PORT,
        metavar="PORT",
        help=f"serve the live page on 127.0.0.1:PORT while it runs ({DEFAULT_PORT})",
    )
    rep.set_defaults(func=_replicate)

    res = sub.add_parser(
        "resume",
        help="go on with a stopped or interrupted session",
        epilog=_examples(
            "dfid resume campaign-session                      # go on where it stopped\n"
            "dfid resume campaign-session --iterations 30      # a larger budget\n"
            "dfid resume campaign-session --config tight.toml  # new [limits] from the next run"
        ),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    res.add_argument("session")
    res.add_argument(
        "--config",
        help="a changed TOML: its [run], [stop], [limits] and [response_limits] apply from the "
        "next run (recorded)",
    )
    res.add_argument("--iterations", type=int, help="total run budget (default: the config's)")
    res.add_argument(
        "--allow-factory",
        action="store_true",
        help="let the session's factory rig (code it names) be imported and run",
    )
    res.add_argument("-q", "--quiet", action="store_true", help="no progress, no messages")
    res.add_argument("-v", "--verbose", action="store_true", help="a line per run off a terminal")
    res.set_defaults(func=_resume)

    swp = sub.add_parser(
        "sweep",
        help="run a grid of campaigns on dask.distributed (local, or a cluster's scheduler)",
        description="Run every point of SWEEP.toml (a [campaign] and a [grid] of its keys) as "
        "a session in OUT/<point>/. Exit status 0: every point ended; 3: some failed; 130: "
        "stopped (run the same command again to go on).",
        epilog=_examples(
            "dfid sweep study.toml                         # a local cluster, a worker per core\n"
            "dfid sweep study.toml --scheduler tcp://head:8786 --out /shared/study"
        ),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    swp.add_argument("sweep", help="the sweep's TOML file (see docs/study.md)")
    swp.add_argument("--out", help="the sweep's folder (default: SWEEP-sweep beside it)")
    swp.add_argument(
        "--scheduler", help="a dask scheduler's address, tcp://HOST:PORT (default: a local cluster)"
    )
    swp.add_argument("--workers", type=int, help="local worker processes (default: one per core)")
    swp.add_argument("-q", "--quiet", action="store_true", help="no progress, no messages")
    swp.add_argument("-v", "--verbose", action="store_true", help="a line per point off a terminal")
    swp.set_defaults(func=_sweep)

    rpt = sub.add_parser(
        "report",
        help="write a session's (or a sweep's) plots and summary.md",
        epilog=_examples(
            "dfid report campaign-session          # campaign-session/report/summary.md\n"
            "dfid report campaign-session --html   # campaign-session/report/report.html\n"
            "dfid report study --out study-report  # a sweep's table and figures"
        ),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    rpt.add_argument("session", help="a session folder, or a sweep's")
    rpt.add_argument("--out", help="folder (default: SESSION/report)")
    rpt.add_argument(
        "--html",
        action="store_true",
        help="one self-contained report.html (figures inline; opens offline, prints to PDF)",
    )
    rpt.set_defaults(func=_report)

    exp = sub.add_parser(
        "export",
        help="write a session's drive for the rig controller",
        epilog=_examples(
            "dfid export campaign-session                        # campaign-session/drive.drv\n"
            "dfid export campaign-session --format csv --out out/\n"
            "dfid export campaign-session --run 7 --out road.drv"
        ),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    exp.add_argument("session")
    exp.add_argument(
        "--format",
        choices=("rpc3", "wav", "csv", "npz", "uff", "tdms", "mdf", "netcdf"),
        default="rpc3",
        help="tdms, mdf and netcdf need pip install 'dfid[formats]'",
    )
    exp.add_argument(
        "--out",
        help="file, or a folder to write drive.<ext> into; missing folders are made "
        "(default: SESSION/drive.<ext>)",
    )
    exp.add_argument("--run", type=int, help="which run (default: the last accepted after run 0)")
    exp.add_argument(
        "--force",
        action="store_true",
        help=f"export a run whose worst NEE is above {EXPORT_NEE_DB:g} dB (it did not replicate)",
    )
    exp.set_defaults(func=_export)

    wat = sub.add_parser(
        "watch",
        help="a live page of a session's runs, in a browser, while it runs",
        epilog=_examples(
            f"dfid watch campaign-session            # http://127.0.0.1:{DEFAULT_PORT}/\n"
            "dfid watch campaign-session --port 9000"
        ),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    wat.add_argument("session", help="the session folder (one being written is fine)")
    wat.add_argument("--port", type=int, default=DEFAULT_PORT, help=f"({DEFAULT_PORT})")
    wat.add_argument(
        "--host",
        default=LOOPBACK,
        help=f"the interface ({LOOPBACK}: this machine only; another one warns)",
    )
    wat.set_defaults(func=_watch)

    args = parser.parse_args(argv)
    try:
        with warnings.catch_warnings():
            warnings.showwarning = _show_warning
            return args.func(args)
    except (DfidError, OSError) as exc:
        print(f"dfid: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("dfid: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # a bug, or a library's failure: still one line, not a traceback
        if os.environ.get("DFID_TRACEBACK"):
            raise
        print(
            f"dfid: error: {type(exc).__name__}: {exc} (unexpected: DFID_TRACEBACK=1 shows "
            "where; please report it)",
            file=sys.stderr,
        )
        return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
