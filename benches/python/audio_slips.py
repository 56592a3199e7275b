"""Frames a busy PulseAudio server drops without a flag, and what a loopback catches of them.

A private server (``tests/audio_server.py``), its null sink looped to its monitor;
``--busy`` processes sorting arrays beside it; ``--count`` one-second band-noise drives
(100-4000 Hz) through ``SoundDeviceRig``, first without a loopback, then with the monitor as
one (``loopback=(1, 1)``). A record that comes back is "bad" when, aligned at its latency,
it is not the drive sample for sample (the null sink loops float32 exactly).

    python benches/python/audio_slips.py [--count 60] [--busy 8] [--rate 16000]
"""

from __future__ import annotations

import argparse
import multiprocessing
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "tests"))

import audio_server  # noqa: E402

from dfid import DaqError, align, signals  # noqa: E402
from dfid.daq import SoundDeviceRig  # noqa: E402


def _sort(stop) -> None:
    a = np.random.default_rng(0).random(4_000_000)
    while not stop.is_set():
        a = np.sort(a[::-1].copy())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--count", type=int, default=60, help="acquisitions per setting")
    parser.add_argument("--busy", type=int, default=8, help="busy processes")
    parser.add_argument(
        "--rate",
        type=int,
        default=audio_server.RATE,
        choices=[audio_server.RATE, *audio_server.SINK_RATES],
    )
    args = parser.parse_args()
    missing = audio_server.available()
    if missing:
        sys.exit(missing)
    stop = multiprocessing.Event()
    busy = [multiprocessing.Process(target=_sort, args=(stop,)) for _ in range(args.busy)]
    for p in busy:
        p.start()
    try:
        with tempfile.TemporaryDirectory() as folder, audio_server.server(Path(folder)) as env:
            audio_server.use(None if args.rate == audio_server.RATE else args.rate, env)
            fs = float(args.rate)
            x = signals.white_pink_noise(1.0, fs, f1=100.0, f2=4000.0, rms=0.1, seed=3)
            x = signals.taper(x, fs, 0.05)
            print(f"{args.count} acquisitions at {args.rate} Hz, {args.busy} busy processes")
            print(f"{'loopback':>8} {'bad':>4} {'refused':>7} {'re-acquisitions':>15}")
            for loopback in (None, (1, 1)):
                rig = SoundDeviceRig(fs, device="pulse", loopback=loopback, retries=6)
                bad = refused = again = 0
                for _ in range(args.count):
                    try:
                        y = rig.run(x)
                    except DaqError:
                        refused += 1
                        continue
                    again += rig.last_retries
                    lag = int(round(align(y, x, fs=fs, max_lag=0.2, fractional=False).lag))
                    bad += bool(np.abs(y[lag:, 0] - x[: len(x) - lag, 0]).max() > 1e-6)
                print(f"{'yes' if loopback else 'no':>8} {bad:>4} {refused:>7} {again:>15}")
    finally:
        stop.set()
        for p in busy:
            p.join()


if __name__ == "__main__":
    main()
