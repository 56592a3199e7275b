"""The ``dfid`` command line."""

from __future__ import annotations

import argparse
import sys

__all__ = ["main"]


def _demo(args: argparse.Namespace) -> int:
    from . import demo

    result = demo.run(
        args.bench,
        args.out,
        taps=args.taps,
        passes=args.passes,
        seed=args.seed,
        progress=sys.stderr.isatty() or args.verbose,
    )
    print(result.summary)
    print(f"report written to {args.out}/ ({len(result.files)} files)")
    return 0


def main(argv: list[str] | None = None) -> int:
    """Run the ``dfid`` command; returns the exit status."""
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
    demo.add_argument("-v", "--verbose", action="store_true", help="print each stage")
    demo.set_defaults(func=_demo)
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except DfidError as exc:
        print(f"dfid: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("dfid: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
