"""Regenerate python/dfid/data/speech_12k.wav, the speech target of the acoustic experiment.

Needs espeak-ng (Debian: ``apt-get install espeak-ng``). The text is our own; the clip is
synthesised, resampled to 12 kHz, low-passed at 4 kHz (8th-order Butterworth, zero phase),
cut or padded to 100,000 samples (8.33 s, as thesis 7.2.3), faded in and out over 20 ms and
normalised to a peak of 0.9. The output is bit-for-bit reproducible for one espeak-ng
version (1.51 made the shipped file).

    python tools/make_speech.py
"""

from __future__ import annotations

import subprocess
import tempfile
from pathlib import Path

import numpy as np
from scipy import signal as sps
from scipy.io import wavfile

TEXT = (
    "Into the last minute of the final, a corner from the right. "
    "It is swung in, headed on, and it is in the back of the net! "
    "They have done it, they have won it!"
)
FS = 12_000
SAMPLES = 100_000
OUT = Path(__file__).resolve().parents[1] / "python" / "dfid" / "data" / "speech_12k.wav"


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        raw = Path(tmp) / "raw.wav"
        subprocess.run(
            ["espeak-ng", "-v", "en-gb", "-s", "190", "-p", "45", "-w", str(raw), TEXT],
            check=True,
        )
        rate, x = wavfile.read(raw)
    x = x.astype(np.float64) / 32768.0
    g = np.gcd(int(rate), FS)
    x = sps.resample_poly(x, FS // g, int(rate) // g)
    x = sps.sosfiltfilt(sps.butter(8, 4000, fs=FS, output="sos"), x)
    x = np.concatenate([x, np.zeros(max(0, SAMPLES - x.size))])[:SAMPLES]
    fade = int(0.02 * FS)
    ramp = 0.5 - 0.5 * np.cos(np.pi * np.arange(fade) / fade)
    x[:fade] *= ramp
    x[-fade:] *= ramp[::-1]
    x *= 0.9 / np.abs(x).max()
    OUT.parent.mkdir(parents=True, exist_ok=True)
    wavfile.write(OUT, FS, np.round(x * 32767).astype(np.int16))
    print(f"wrote {OUT} ({SAMPLES} samples, {SAMPLES / FS:.2f} s at {FS} Hz)")


if __name__ == "__main__":
    main()
