"""The ``dfid`` command's arguments: one function per command."""

from __future__ import annotations

import argparse

from ..benches import BENCHES
from ..campaign.watch import DEFAULT_PORT, LOOPBACK
from . import campaigns, editing, files, programmes
from .common import examples
from .files import EXPORT_NEE_DB


def build() -> argparse.ArgumentParser:
    """The ``dfid`` command's parser; each command sets ``func``, which runs it."""
    from .. import __version__

    parser = argparse.ArgumentParser(
        prog="dfid",
        description="Drive file identification for test rigs.",
        epilog=examples(
            "dfid demo                                    # the thesis bench end to end\n"
            "dfid replicate campaign.toml                 # identify, iterate, record\n"
            "dfid resume campaign-session                 # after Ctrl-C, a crash or a kill\n"
            "dfid report campaign-session                 # summary.md and figures\n"
            "dfid watch campaign-session                  # a live page of the runs\n"
            "dfid export campaign-session --out road.drv  # the drive for the controller\n"
            "dfid sweep study.toml --out study            # a grid of campaigns on dask\n"
            "dfid edit road.rsp --out short.rsp           # cut what does no fatigue damage\n"
            "dfid programme week.toml --out week          # iterate events, write a schedule\n"
            "dfid play week                               # play it; resumable after a kill\n"
            "dfid COMMAND --help                          # a command's options"
        ),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"dfid {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    for add in (
        _demo,
        _replicate,
        _resume,
        _sweep,
        _report,
        _export,
        _watch,
        _edit,
        _programme,
        _play,
    ):
        add(sub)
    return parser


def _demo(sub) -> None:
    """Add the ``demo`` command."""
    demo = sub.add_parser(
        "demo",
        help="identify a thesis bench, replicate its service target, write a report",
        epilog=examples(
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
    demo.set_defaults(func=campaigns.demo)


def _replicate(sub) -> None:
    """Add the ``replicate`` command."""
    rep = sub.add_parser(
        "replicate",
        help="start a replication campaign from a TOML config",
        epilog=examples(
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
    rep.set_defaults(func=campaigns.replicate)


def _resume(sub) -> None:
    """Add the ``resume`` command."""
    res = sub.add_parser(
        "resume",
        help="go on with a stopped or interrupted session",
        epilog=examples(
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
    res.set_defaults(func=campaigns.resume)


def _sweep(sub) -> None:
    """Add the ``sweep`` command."""
    swp = sub.add_parser(
        "sweep",
        help="run a grid of campaigns on dask.distributed (local, or a cluster's scheduler)",
        description="Run every point of SWEEP.toml (a [campaign] and a [grid] of its keys) as "
        "a session in OUT/<point>/. Exit status 0: every point ended; 3: some failed; 130: "
        "stopped (run the same command again to go on).",
        epilog=examples(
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
    swp.set_defaults(func=campaigns.sweep)


def _report(sub) -> None:
    """Add the ``report`` command."""
    rpt = sub.add_parser(
        "report",
        help="write a session's (or a sweep's) plots and summary.md",
        epilog=examples(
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
    rpt.set_defaults(func=files.report)


def _export(sub) -> None:
    """Add the ``export`` command."""
    exp = sub.add_parser(
        "export",
        help="write a session's drive for the rig controller",
        epilog=examples(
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
    exp.set_defaults(func=files.export)


def _watch(sub) -> None:
    """Add the ``watch`` command."""
    wat = sub.add_parser(
        "watch",
        help="a live page of a session's runs, in a browser, while it runs",
        epilog=examples(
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
    wat.set_defaults(func=campaigns.watch)


def _edit(sub) -> None:
    """Add the ``edit`` command."""
    from ..edit import EXPONENTS, JOIN, KEEP_DAMAGE, WINDOW

    ed = sub.add_parser(
        "edit",
        help="shorten a target by the stretches that do no fatigue damage on any channel",
        description="Fatigue-sensitive editing: cut the stretches that carry little rainflow "
        "pseudo-damage on every channel (the same cut times on all channels), keep every "
        "channel's peak and valley, join what is left with short crossfades, and write the "
        "edit list (the kept intervals in the original's samples) beside the edited file.",
        epilog=examples(
            "dfid edit road.rsp                 # road-edited.rsp and road-edited.edit.json\n"
            "dfid edit road.rsp --keep-damage 0.9 --out short.csv\n"
            "dfid edit road.rsp --exponents 5 --window 1 --join 0.5"
        ),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    ed.add_argument(
        "target", help="a time-history file (RPC III, WAV, CSV, NPZ, UFF, TDMS, MDF, netCDF)"
    )
    ed.add_argument(
        "--out", help="the edited file; its format from its extension (TARGET-edited.EXT)"
    )
    ed.add_argument(
        "--keep-damage",
        type=float,
        default=KEEP_DAMAGE,
        help=f"share of every channel's damage kept at every exponent ({KEEP_DAMAGE:g})",
    )
    ed.add_argument(
        "--exponents",
        type=float,
        nargs="+",
        default=list(EXPONENTS),
        metavar="M",
        help=f"Basquin exponents ({' '.join(f'{m:g}' for m in EXPONENTS)})",
    )
    ed.add_argument("--window", type=float, default=WINDOW, help=f"damage window, s ({WINDOW:g})")
    ed.add_argument("--join", type=float, default=JOIN, help=f"each join's crossfade, s ({JOIN:g})")
    ed.add_argument(
        "--band", type=float, nargs=2, metavar=("LO", "HI"), help="Hz, for the ASD comparison"
    )
    ed.set_defaults(func=editing.edit)


def _programme(sub) -> None:
    """Add the ``programme`` command."""
    pr = sub.add_parser(
        "programme",
        help="iterate a durability programme's events and write its drives and schedule",
        description="Run every event of PROGRAMME.toml (a target, edited or not, and its "
        "campaign) as a session on dask, then write each event's drive (RPC III), the "
        "schedule (sequence.csv, programme.json) and the programme's pseudo-damage per "
        "channel against the reference road's. Run the same command again to go on.",
        epilog=examples(
            "dfid programme week.toml                  # week-programme/\n"
            "dfid programme week.toml --out /shared/week --scheduler tcp://head:8786"
        ),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    pr.add_argument("programme", help="the programme's TOML file")
    pr.add_argument("--out", help="its folder (default: PROGRAMME-programme beside it)")
    pr.add_argument("--scheduler", help="a dask scheduler's address (default: a local cluster)")
    pr.add_argument("--workers", type=int, help="local worker processes (default: one per core)")
    pr.add_argument("-q", "--quiet", action="store_true", help="no progress, no messages")
    pr.add_argument("-v", "--verbose", action="store_true", help="a line per event off a terminal")
    pr.set_defaults(func=programmes.programme)


def _play(sub) -> None:
    """Add the ``play`` command."""
    pl = sub.add_parser(
        "play",
        help="play a programme's schedule on its rig, every pass recorded and watched",
        description="Play the passes of FOLDER's schedule not yet played, in order. Killed "
        "at any point, the same command plays exactly the rest: a pass cut off is played "
        "again, none is lost or doubled. Each pass's response is checked against its "
        "event's first pass (RMS and peak per channel), so that a specimen that changes is "
        "flagged.",
        epilog=examples("dfid play week-programme\ndfid play week-programme --no-pauses"),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    pl.add_argument("folder", help="a folder dfid programme wrote")
    pl.add_argument(
        "--no-pauses", action="store_true", help="do not wait the pauses (a simulated rig)"
    )
    pl.add_argument(
        "--allow-factory",
        action="store_true",
        help="let the programme's factory rig (code it names) be imported and run",
    )
    pl.add_argument("-q", "--quiet", action="store_true", help="no messages")
    pl.set_defaults(func=programmes.play_programme)
