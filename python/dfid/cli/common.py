"""What every command shares: its messages, its help pages' examples."""

from __future__ import annotations

import argparse
import sys


def say(args: argparse.Namespace, text: str) -> None:
    """A stage message on stderr, unless ``--quiet``."""
    if not getattr(args, "quiet", False):
        print(f"dfid: {text}", file=sys.stderr, flush=True)


def examples(lines: str) -> str:
    """A help page's examples section."""
    return "examples:\n" + "\n".join(f"  {line}" for line in lines.splitlines())


def figures_hint(files: list) -> None:
    """Say how to get figures when matplotlib is missing."""
    from .. import plot

    if not plot.available():
        print("dfid: the report has no figures: pip install 'dfid[plot]' to get them")
