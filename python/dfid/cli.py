"""The ``dfid`` command line: ``demo``, ``replicate``, ``resume``, ``report``, ``export``."""

from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import Path

__all__ = ["main"]


def _demo(args: argparse.Namespace) -> int:
    from . import demo

    result = demo.run(
        args.bench,
        args.out,
        taps=args.taps,
        passes=args.passes,
        seed=args.seed,
        newton_runs=args.newton_runs,
        pt_runs=args.pt_runs,
        methods=("newton", "pt") if args.method == "both" else (args.method,),
        progress=sys.stderr.isatty() or args.verbose,
    )
    print(result.summary)
    print(f"report written to {args.out}/ ({len(result.files)} files)")
    return 0


def _say(args: argparse.Namespace, text: str) -> None:
    if not args.quiet:
        print(f"dfid: {text}", file=sys.stderr, flush=True)


def _campaign(session, config, args: argparse.Namespace, iterations: int | None, rig=None) -> int:
    """Run (or go on with) the replication of ``session`` as ``config`` describes, on
    ``rig`` (default: a new one from ``config``)."""
    from . import session as sessions
    from .progress import ProgressBar
    from .replicate import ConvergenceWarning

    rig = config.rig() if rig is None else rig
    model = session.model()
    method = config.method(model)
    if config.align:
        from .acoustic import AlignedRig

        rig = AlignedRig(rig, model)
    limits, clip = config.limits()
    options = config.run_options
    configured = options.pop("iterations")
    budget = configured if iterations is None else iterations
    done = len(session.runs)
    bar = ProgressBar(budget, "run", enabled=False if args.quiet else None)
    relaxed = [0]

    def on_run(run: int, info: dict) -> None:
        relaxed[0] += not info["accepted"]
        worst = max(float(v) for v in info["nee_db"])
        note = f", {relaxed[0]} relaxed" if relaxed[0] else ""
        bar.update(run + 1, f"NEE {worst:7.2f} dB{note}")
        if not bar.enabled and args.verbose:
            flag = "" if info["accepted"] else " (rejected, step halved)"
            print(f"dfid: run {run:4d}  NEE {worst:8.2f} dB{flag}", file=sys.stderr, flush=True)

    if done:
        _say(args, f"resuming {session.path} after {done} recorded runs (replaying them)")
    with sessions.stop_on_interrupt() as requested, warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)  # the summary line says it
        result = sessions.run(
            session,
            rig,
            method,
            iterations=budget,
            limits=limits,
            clip=clip,
            stop=config.criterion(),
            on_run=on_run,
            stop_requested=requested,
            **options,
        )
    bar.close()
    best = session.best_run()
    nee = ", ".join(f"{float(v):.2f}" for v in session.runs[best]["metrics"]["nee_db"])
    print(f"{result.message}; best run {best}: NEE [{nee}] dB; session in {session.path}")
    if result.status == 3:
        print(f"stopped on request; go on with: dfid resume {session.path}")
        return 130
    return 0


def _replicate(args: argparse.Namespace) -> int:
    from . import config as configs
    from . import session as sessions

    path = Path(args.config)
    config = configs.load(path)
    folder = (
        Path(args.session)
        if args.session
        else path.with_suffix("").with_name(path.stem + "-session")
    )
    if (folder / "manifest.json").exists():
        print(f"dfid: {folder} already holds a session; run: dfid resume {folder}", file=sys.stderr)
        return 2
    _say(args, "building the rig and target, then identifying the model")
    session, rig = sessions.start(config, folder, path.read_text(), progress=not args.quiet)
    _say(args, f"rig: {rig!r}")
    return _campaign(session, config, args, args.iterations, rig)


def _resume(args: argparse.Namespace) -> int:
    from .config import Config
    from .session import Session

    session = Session.open(args.session)
    raw = session.manifest["config"]
    if not raw:
        print("dfid: this session was not started from a configuration", file=sys.stderr)
        return 2
    config = Config(raw, Path(session.manifest["config_dir"] or args.session))
    return _campaign(session, config, args, args.iterations)


def _report(args: argparse.Namespace) -> int:
    from . import report
    from .session import Session

    session = Session.open(args.session)
    out = Path(args.out) if args.out else session.path / "report"
    files = report.write(session, out)
    print(f"report written to {out}/ ({len(files)} files)")
    return 0


def _export(args: argparse.Namespace) -> int:
    from . import io
    from .session import Session

    session = Session.open(args.session)
    drive = session.drive(args.run)
    ext = {"rpc3": ".drv", "wav": ".wav", "csv": ".csv", "npz": ".npz"}[args.format]
    out = Path(args.out) if args.out else session.path / f"drive{ext}"
    io.write(out, drive, format=args.format)
    run = session.best_run() if args.run is None else args.run
    print(f"run {run}'s drive ({drive.data.shape[0]} samples x {drive.n_channels}) -> {out}")
    return 0


def main(argv: list[str] | None = None) -> int:
    """Run the ``dfid`` command; returns the exit status.

    Parameters
    ----------
    argv : list of str, optional
        Default ``sys.argv[1:]``.
    """
    from . import __version__
    from .demo import BENCHES
    from .exceptions import DfidError

    parser = argparse.ArgumentParser(
        prog="dfid", description="Drive file identification for test rigs."
    )
    parser.add_argument("--version", action="version", version=f"dfid {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)

    demo = sub.add_parser(
        "demo", help="identify a thesis bench, replicate its service target, write a report"
    )
    demo.add_argument("--bench", default="mild_cubic", choices=sorted(BENCHES))
    demo.add_argument("--out", default="dfid-report", help="report folder (default: dfid-report)")
    demo.add_argument("--taps", type=int, default=1000)
    demo.add_argument("--passes", type=int, default=100)
    demo.add_argument("--seed", type=int, default=7)
    demo.add_argument("--newton-runs", type=int, default=10, help="Newton ILC rig runs")
    demo.add_argument("--pt-runs", type=int, default=30, help="PT-Fx-LMS rig runs")
    demo.add_argument(
        "--method",
        choices=("both", "newton", "pt"),
        default="both",
        help="replicate with Newton ILC, the thesis's PT-Fx-LMS, or both (default)",
    )
    demo.add_argument("-v", "--verbose", action="store_true", help="print each stage")
    demo.set_defaults(func=_demo)

    rep = sub.add_parser("replicate", help="start a replication campaign from a TOML config")
    rep.add_argument("config", help="the campaign's TOML file (see dfid.config)")
    rep.add_argument("--session", help="session folder (default: CONFIG-session beside it)")
    rep.add_argument("--iterations", type=int, help="override [run] iterations")
    rep.add_argument("-q", "--quiet", action="store_true", help="no progress, no messages")
    rep.add_argument("-v", "--verbose", action="store_true", help="a line per run off a terminal")
    rep.set_defaults(func=_replicate)

    res = sub.add_parser("resume", help="go on with a stopped or interrupted session")
    res.add_argument("session")
    res.add_argument("--iterations", type=int, help="total run budget (default: the config's)")
    res.add_argument("-q", "--quiet", action="store_true", help="no progress, no messages")
    res.add_argument("-v", "--verbose", action="store_true", help="a line per run off a terminal")
    res.set_defaults(func=_resume)

    rpt = sub.add_parser("report", help="write a session's plots and summary.md")
    rpt.add_argument("session")
    rpt.add_argument("--out", help="folder (default: SESSION/report)")
    rpt.set_defaults(func=_report)

    exp = sub.add_parser("export", help="write a session's drive for the rig controller")
    exp.add_argument("session")
    exp.add_argument("--format", choices=("rpc3", "wav", "csv", "npz"), default="rpc3")
    exp.add_argument("--out", help="file (default: SESSION/drive.<ext>)")
    exp.add_argument("--run", type=int, help="which run (default: the last accepted)")
    exp.set_defaults(func=_export)

    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except DfidError as exc:
        print(f"dfid: error: {exc}", file=sys.stderr)
        return 2
    except FileNotFoundError as exc:
        print(f"dfid: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("dfid: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
