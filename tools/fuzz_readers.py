"""Mutation fuzz of dfid's file readers: valid files of every format, mutated (bytes flipped,
truncated, spliced, header numbers enlarged), read in worker processes under a 2 GB address
space limit and a 5 s alarm. Prints the tally per format: read, FileFormatError, another
exception (a defect), hang (a defect), crash or out of memory (a defect).

    python tools/fuzz_readers.py [--cases 3000] [--seed 0]
"""

from __future__ import annotations

import argparse
import collections
import multiprocessing as mp
import os
import re
import resource
import signal
import tempfile
from pathlib import Path

import numpy as np

FORMATS = ("drv", "wav", "csv", "npz", "uff", "tdms", "mf4", "nc")


def _seeds(folder: Path) -> dict[str, bytes]:
    from dfid import io

    rng = np.random.default_rng(0)
    history = io.TimeHistory(rng.standard_normal((600, 2)), 500.0, ("a", "b"), ("m", "N"))
    out = {}
    for ext in FORMATS:
        path = folder / f"seed.{ext}"
        io.write(path, history)
        out[ext] = path.read_bytes()
    return out


def _mutate(data: bytes, rng: np.random.Generator) -> bytes:
    b = bytearray(data)
    kind = rng.integers(5)
    if kind == 0:  # flip bytes
        for _ in range(int(rng.integers(1, 20))):
            b[int(rng.integers(len(b)))] = int(rng.integers(256))
    elif kind == 1:  # truncate
        b = b[: int(rng.integers(len(b)))]
    elif kind == 2:  # splice a copy of a chunk elsewhere
        i, j = sorted(int(v) for v in rng.integers(len(b), size=2))
        k = int(rng.integers(len(b)))
        b[k:k] = b[i:j]
    elif kind == 3:  # enlarge a number in a text header
        text = bytes(b)
        spans = [m.span() for m in re.finditer(rb"\d+", text[:4096])]
        if spans:
            s, e = spans[int(rng.integers(len(spans)))]
            big = str(int(rng.choice([0, 2**31 - 1, 10**7, 10**12, 2**63]))).encode()
            b[s:e] = big
    else:  # overwrite a 4- or 8-byte little-endian integer with a huge one
        i = int(rng.integers(max(1, len(b) - 8)))
        b[i : i + 8] = int(rng.choice([2**31 - 1, 2**40, 2**62])).to_bytes(8, "little")
    return bytes(b)


def _limit() -> None:
    resource.setrlimit(resource.RLIMIT_AS, (2 << 30, 2 << 30))


class _Hang(Exception):
    pass


def _alarm(signum, frame):
    raise _Hang


def _one(job: tuple[str, bytes]) -> tuple[str, str, str]:
    from dfid import io
    from dfid.exceptions import FileFormatError

    ext, data = job
    signal.signal(signal.SIGALRM, _alarm)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / f"case.{ext}"
        path.write_bytes(data)
        signal.alarm(5)
        try:
            io.read(path)
            outcome, detail = "read", ""
        except FileFormatError:
            outcome, detail = "FileFormatError", ""
        except _Hang:
            outcome, detail = "hang", ""
        except MemoryError:
            outcome, detail = "out of memory", ""
        except Exception as exc:  # the defects this counts
            outcome, detail = "other exception", type(exc).__name__
        finally:
            signal.alarm(0)
    return ext, outcome, detail


def main() -> None:
    import logging

    logging.getLogger("nptdms").setLevel(logging.ERROR)  # it logs each bad string, whole
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", type=int, default=3000)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    rng = np.random.default_rng(args.seed)
    with tempfile.TemporaryDirectory() as tmp:
        seeds = _seeds(Path(tmp))
    jobs = []
    for i in range(args.cases):
        ext = FORMATS[i % len(FORMATS)]
        jobs.append((ext, _mutate(seeds[ext], rng)))
    tally: dict[str, collections.Counter] = {e: collections.Counter() for e in FORMATS}
    kinds: collections.Counter = collections.Counter()
    ctx = mp.get_context("fork")
    pending = list(range(len(jobs)))
    while pending:
        # A reader stuck in C code ignores the alarm: a case that outlasts 20 s is a hang,
        # and its pool is replaced (the cases still queued are sent again).
        pool = ctx.Pool(2, initializer=_limit, maxtasksperchild=100)
        asked = {i: pool.apply_async(_one, (jobs[i],)) for i in pending[:400]}
        done = []
        for i, result in asked.items():
            try:
                ext, outcome, detail = result.get(timeout=20)
            except mp.TimeoutError:
                ext, outcome, detail = jobs[i][0], "hang", ""
                done.append(i)
                tally[ext][outcome] += 1
                break
            except Exception as exc:  # the worker died: a crash or the memory limit
                ext, outcome, detail = jobs[i][0], f"crash ({type(exc).__name__})", ""
            tally[ext][outcome] += 1
            if detail:
                kinds[f"{ext}: {detail}"] += 1
            done.append(i)
        pool.terminate()
        pool.join()
        pending = [i for i in pending if i not in set(done)]
    outcomes = sorted({o for c in tally.values() for o in c})
    print(f"{args.cases} mutated files, seed {args.seed}")
    print("| format | " + " | ".join(outcomes) + " |")
    print("|---|" + "---|" * len(outcomes))
    for ext in FORMATS:
        print(f"| {ext} | " + " | ".join(str(tally[ext][o]) for o in outcomes) + " |")
    if kinds:
        print("other exceptions: " + ", ".join(f"{k} ×{n}" for k, n in kinds.most_common()))
    os._exit(0)


if __name__ == "__main__":
    main()
