"""The commands of a durability programme: ``programme`` (iterate its events, write its
drives and schedule) and ``play`` (play the schedule, resumable)."""

from __future__ import annotations

import argparse
from pathlib import Path

from .common import say


def programme(args: argparse.Namespace) -> int:
    from ..campaign import play, programme, schedule

    path = Path(args.programme)
    prog = programme.load(path)
    out = Path(args.out) if args.out else path.with_suffix("").with_name(path.stem + "-programme")
    passes = prog.passes()
    say(
        args,
        f"{len(prog.events)} events, {len(passes)} passes; each event a session in {out}/events/",
    )
    record = schedule.build(
        prog,
        out,
        scheduler=args.scheduler,
        workers=args.workers,
        progress=False if args.quiet else None,
        verbose=args.verbose,
        say=lambda text: say(args, text),
    )
    hours = record["seconds"] / 3600
    drives = out / "drives"
    print(f"programme {record['name']}: {len(passes)} passes, {hours:.2f} h; drives in {drives}/")
    print("\n".join(schedule.damage_lines(record)))
    report = play.report(out)
    print(f"schedule {out / 'sequence.csv'}; report {report}; play it with: dfid play {out}")
    return 0


def play_programme(args: argparse.Namespace) -> int:
    import time

    from ..campaign import play, schedule

    folder = Path(args.folder)
    total = len(schedule.opened(folder)["passes"])
    done = play.play(
        folder,
        allow_factory=args.allow_factory,
        wait=(lambda seconds: None) if args.no_pauses else time.sleep,
        say=lambda text: say(args, text),
    )
    flagged = sum(bool(e.get("flags")) for e in done)
    note = f"; {flagged} passes flagged against their event's first pass" if flagged else ""
    report = play.report(folder)
    print(f"{len(done)} of {total} passes played{note}; record {folder / 'play' / 'passes.jsonl'}")
    print(f"report {report}")
    return 0
