"""Fuzz every reader with mutated files, far past what the test suite draws: how many read,
how many raise FileFormatError, and how many raise anything else or hang (the goal: 0).

The mutations are the test suite's (``tests/test_fuzz.py``: byte flips, cuts, splices and
large integers written over the file a dfid writer made); each read has ``--timeout``
seconds (SIGALRM) before it counts as a hang.

    python benches/python/fuzz_readers.py [--examples 1000] [--timeout 10] [--seed 0]
"""

from __future__ import annotations

import argparse
import logging
import signal
import sys
import time
import warnings
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "tests"))

import hypothesis  # noqa: E402
from hypothesis import HealthCheck, given, settings  # noqa: E402
from test_fuzz import EXTENSIONS, as_file, mutated  # noqa: E402

from dfid import io  # noqa: E402
from dfid.exceptions import FileFormatError  # noqa: E402


class Hang(Exception):
    pass


def _alarm(_signum, _frame):
    raise Hang


def fuzz(ext: str, examples: int, timeout: int, seed: int) -> dict:
    counts = {"read": 0, "refused": 0, "generic": 0, "hang": 0}
    found: list[str] = []

    @settings(
        max_examples=examples,
        deadline=None,
        database=None,
        suppress_health_check=list(HealthCheck),
    )
    @given(mutated(ext))
    def check(data: bytes) -> None:
        with as_file(data, ext) as name:
            signal.alarm(timeout)
            try:
                io.read(name)
                counts["read"] += 1
            except FileFormatError:
                counts["refused"] += 1
            except Hang:
                counts["hang"] += 1
                found.append(f"hang after {timeout} s")
            except Exception as exc:  # what the goal counts
                counts["generic"] += 1
                found.append(f"{type(exc).__name__}: {exc}"[:160])
            finally:
                signal.alarm(0)

    hypothesis.seed(seed)(check)()
    counts["examples"] = sum(counts[k] for k in ("read", "refused", "generic", "hang"))
    counts["found"] = sorted(set(found))[:5]
    return counts


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--examples", type=int, default=1000, help="mutated files per format")
    parser.add_argument("--timeout", type=int, default=10, help="seconds before a read hangs")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--formats", nargs="+", default=list(EXTENSIONS))
    args = parser.parse_args()
    signal.signal(signal.SIGALRM, _alarm)
    warnings.simplefilter("ignore")
    # The libraries' complaints about the files they refused (logged, or raised from their
    # objects' destructors) are not what is counted here.
    logging.disable(logging.WARNING)
    sys.unraisablehook = lambda _unraisable: None
    print(
        f"{'format':>6} {'files':>6} {'read':>6} {'refused':>7} {'generic':>7} {'hang':>5} {'s':>6}"
    )
    for ext in args.formats:
        start = time.perf_counter()
        c = fuzz(ext, args.examples, args.timeout, args.seed)
        took = time.perf_counter() - start
        print(
            f"{ext:>6} {c['examples']:>6} {c['read']:>6} {c['refused']:>7} {c['generic']:>7} "
            f"{c['hang']:>5} {took:>6.0f}",
            flush=True,
        )
        for line in c["found"]:
            print(f"         {line}")


if __name__ == "__main__":
    main()
