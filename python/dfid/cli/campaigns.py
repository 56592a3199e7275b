"""The commands that run campaigns: ``demo``, ``replicate``, ``resume``, ``watch``,
``sweep``."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .common import figures_hint, say


def demo(args: argparse.Namespace) -> int:
    from ..campaign import demo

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
        say=lambda text: say(args, text),
    )
    sections = files[0].read_text().split("\n## ")
    shown = next((x for x in sections if x.startswith("Replication")), sections[1])
    print(shown.split("\n", 1)[1].strip())  # the replication's table
    print(f"session in {args.out}/; report in {files[0].parent}/ ({len(files)} files)")
    figures_hint(files)
    return 0


def _campaign(session, config, args: argparse.Namespace, built=None) -> int:
    """Run (or go on with) ``session`` as ``config`` describes; print how it ended."""
    from .. import campaign

    if session.runs:
        say(args, f"resuming {session.path} after {len(session.runs)} recorded runs (replaying)")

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


def replicate(args: argparse.Namespace) -> int:
    from .. import campaign

    path = Path(args.config)
    config = campaign.load(path)
    folder = (
        Path(args.session)
        if args.session
        else path.with_suffix("").with_name(path.stem + "-session")
    )
    say(args, "building the rig and target, then identifying the model")
    try:
        session, built = campaign.start(
            config, folder, path.read_text(), progress=not args.quiet, say=lambda t: say(args, t)
        )
    except KeyboardInterrupt:
        print(
            "dfid: interrupted before the first run: nothing was kept (run the same command "
            "again to start over)",
            file=sys.stderr,
        )
        return 130
    say(args, f"rig: {built.rig!r}")
    if args.watch is None:
        return _campaign(session, config, args, built)
    with _watching(args, session.path, args.watch):
        return _campaign(session, config, args, built)


def _watching(args: argparse.Namespace, folder: Path, port: int):
    """The live page of ``folder`` on this machine, served while the campaign runs."""
    from ..campaign.watch import Watch

    watch = Watch(folder, port=port)
    say(args, f"watch the runs at {watch.url} (while the campaign runs)")
    return watch


def watch(args: argparse.Namespace) -> int:
    from ..campaign.watch import serve

    serve(args.session, host=args.host, port=args.port)
    return 0


def resume(args: argparse.Namespace) -> int:
    from .. import campaign
    from ..campaign import Session

    session = Session.open(args.session)
    if args.config:
        config = campaign.load(args.config)
        changed = campaign.amend(session, config, Path(args.config).read_text())
        what = ", ".join(f"[{t}]" for t in changed) if changed else "nothing"
        say(args, f"{args.config} changes {what} from run {len(session.runs)} on")
    else:
        config = campaign.resume_config(session)
        factory = getattr(config.rig, "factory", None)
        if factory and not args.allow_factory:
            from ..exceptions import SessionError

            raise SessionError(
                f"{session.path}'s rig is built by code ({factory!r}, imported from "
                f"{session.manifest.get('config_dir')}): resuming would import and run it, and "
                "a session folder can name any code. Resume only a session you trust: "
                "--allow-factory, or --config with your own TOML"
            )
    return _campaign(session, config, args)


def sweep(args: argparse.Namespace) -> int:
    from ..campaign import sweep as sweeps

    path = Path(args.sweep)
    if args.scheduler and args.workers is not None:
        raise sweeps.SweepError(
            "--workers sizes the local cluster; a scheduler's cluster has the workers it has"
        )
    sweep = sweeps.load(path)
    out = Path(args.out) if args.out else path.with_suffix("").with_name(path.stem + "-sweep")
    say(args, f"{len(sweep.points)} points, every one checked; results in {out}/")
    rows = sweeps.run(
        sweep,
        out,
        scheduler=args.scheduler,
        workers=args.workers,
        progress=False if args.quiet else None,
        verbose=args.verbose,
        say=lambda text: say(args, text),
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
