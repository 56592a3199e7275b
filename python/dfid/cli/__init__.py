"""The ``dfid`` command line: ``demo``, ``replicate``, ``resume``, ``sweep``, ``report``,
``export``, ``watch``, ``edit``, ``programme``, ``play``."""

from __future__ import annotations

import os
import sys
import warnings

__all__ = ["main"]


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """A warning at the command line: one line, no source excerpt."""
    print(f"dfid: warning: {message}", file=sys.stderr, flush=True)


def main(argv: list[str] | None = None) -> int:
    """Run the ``dfid`` command; returns the exit status.

    Parameters
    ----------
    argv : list of str, optional
        Default ``sys.argv[1:]``.
    """
    from ..exceptions import DfidError
    from .parser import build

    parser = build()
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
