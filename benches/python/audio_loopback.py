"""Acquisitions through a real PulseAudio server with the machine loaded: is each one what
was played, re-acquired, or refused? (issue 27's goal: no silent bad record.)

A private server (``tests/audio_server.py``) with null sinks at 48 and 44.1 kHz looped to
their monitors; both cores kept busy by spinning processes; ``--count`` acquisitions per
rate of a faded 0.5 s, 440 Hz tone at 0.3 full scale through ``SoundDeviceRig`` and the
measurement gate. Each passed record is scored by its correlation coefficient with the
drive at the lag where it is largest (1: every sample is the drive's, late by the latency).
A rate the server would resample is refused when the rig is made.

    python benches/python/audio_loopback.py [--count 16] [--idle]
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "tests"))

import audio_server  # noqa: E402

from dfid import DaqError, ParameterError, align, signals  # noqa: E402
from dfid.daq import SoundDeviceRig  # noqa: E402
from dfid.gate import DEFAULT_GATE  # noqa: E402

SPIN = "import time\nt = time.time()\nwhile time.time() - t < 900: pass"


def coefficient(y: np.ndarray, x: np.ndarray, fs: float) -> float:
    """The correlation coefficient of ``y`` with ``x`` over their overlap at the lag
    :func:`dfid.align` finds (within 0.2 s)."""
    lag = int(round(align(y, x, fs=fs, max_lag=0.2, fractional=False).lag))
    a, b = y[max(lag, 0) :, 0], x[: len(x) - max(lag, 0), 0]
    return float(a @ b / np.sqrt((a @ a) * (b @ b)))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--count", type=int, default=16, help="acquisitions per rate")
    parser.add_argument("--idle", action="store_true", help="leave the cores idle")
    args = parser.parse_args()
    missing = audio_server.available()
    if missing:
        sys.exit(missing)
    spin = (
        []
        if args.idle
        else [
            subprocess.Popen(
                [
                    sys.executable,
                    "-c",
                    "import time\nt = time.time()\nwhile time.time() - t < 900: pass",
                ]
            )
            for _ in range(2)
        ]
    )
    try:
        with tempfile.TemporaryDirectory() as folder, audio_server.server(Path(folder)) as env:
            audio_server.use(None, env)
            try:
                SoundDeviceRig(12_000.0, device="pulse")
                print(f"12 kHz on the {audio_server.RATE} Hz sink: NOT refused")
            except ParameterError as exc:
                print(f"12 kHz on the {audio_server.RATE} Hz sink: refused ({exc})")
            print(f"{'rate':>7} {'passed':>6} {'refused':>7} {'re-acquired':>11} {'worst':>10}")
            for rate in audio_server.SINK_RATES:
                audio_server.use(rate, env)
                rig = SoundDeviceRig(float(rate), device="pulse", retries=3)
                n = rate // 2
                tone = 0.3 * np.sin(2 * np.pi * 440.0 * np.arange(n) / rate)[:, None]
                x = signals.taper(tone, rate, 0.05)
                scores, refused, again = [], 0, 0
                for _ in range(args.count):
                    try:
                        y, record = DEFAULT_GATE.acquire(rig, x)
                    except DaqError:
                        refused += 1
                        continue
                    again += bool(record["retries"] or rig.last_retries)
                    scores.append(coefficient(y, x, rate))
                worst = f"{min(scores):.7f}" if scores else "-"
                print(f"{rate:>7} {len(scores):>6} {refused:>7} {again:>11} {worst:>10}")
    finally:
        for p in spin:
            p.kill()


if __name__ == "__main__":
    main()
