"""A private PulseAudio server for the real-audio tests: a null sink whose monitor is the
default source, so what a client plays comes back on its input (through PortAudio's ALSA
plugin, as a desk's sound card would be reached)."""

from __future__ import annotations

import contextlib
import os
import shutil
import subprocess
import time
from collections.abc import Iterator
from pathlib import Path

#: The sink's rate: the tests play at it, so PulseAudio resamples nothing (its ALSA plugin
#: returns garbage, NaN included, on a resampled input stream).
RATE = 16_000

#: Further null sinks, at the rates a desk's server runs at (PulseAudio's default is 48 kHz):
#: :func:`use` makes one the default.
SINK_RATES = (48_000, 44_100)

MISSING = (
    "the real-audio tests need PulseAudio and PortAudio: apt-get install pulseaudio "
    "libportaudio2 libasound2-plugins (make system-deps), and pip install sounddevice"
)


def available() -> str | None:
    """What is missing for a server here, or None."""
    if shutil.which("pulseaudio") is None or shutil.which("pactl") is None:
        return MISSING
    try:
        import sounddevice  # noqa: F401
    except (ImportError, OSError):
        return MISSING
    return None


@contextlib.contextmanager
def server(folder: Path) -> Iterator[dict[str, str]]:
    """Run a PulseAudio server with its runtime files in ``folder``; yields the environment
    a client needs (also set in this process's ``os.environ`` meanwhile)."""
    folder.mkdir(parents=True, exist_ok=True)
    os.chmod(folder, 0o700)
    env = {"XDG_RUNTIME_DIR": str(folder), "HOME": str(folder)}
    full = {**os.environ, **env}
    log = open(folder / "pulseaudio.log", "wb")  # noqa: SIM115 - closed below
    proc = subprocess.Popen(
        [
            "pulseaudio",
            "-n",  # no default.pa: only what is loaded here
            "--daemonize=no",
            "--exit-idle-time=-1",
            "--log-target=stderr",
            "--load=module-native-protocol-unix",
            f"--load=module-null-sink sink_name=dfid rate={RATE} format=float32le channels=2",
            *(
                f"--load=module-null-sink sink_name=dfid{rate} rate={rate} format=float32le "
                "channels=2"
                for rate in SINK_RATES
            ),
        ],
        env=full,
        stdout=log,
        stderr=subprocess.STDOUT,
    )
    saved = {k: os.environ.get(k) for k in env}
    try:
        deadline = time.monotonic() + 20
        while subprocess.run(["pactl", "info"], env=full, capture_output=True).returncode:
            if proc.poll() is not None or time.monotonic() > deadline:
                raise RuntimeError(
                    "PulseAudio did not start: " + (folder / "pulseaudio.log").read_text()[-2000:]
                )
            time.sleep(0.1)
        for command in (["set-default-sink", "dfid"], ["set-default-source", "dfid.monitor"]):
            subprocess.run(["pactl", *command], env=full, check=True, capture_output=True)
        os.environ.update(env)
        import sounddevice

        # PortAudio lists ALSA's devices when it starts, and lists "pulse" only where a
        # server answers: start it again now that one does.
        sounddevice._terminate()
        sounddevice._initialize()
        yield env
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
        log.close()


def use(rate: int | None, env: dict[str, str]) -> None:
    """Make the null sink at ``rate`` (one of :data:`SINK_RATES`; None: the one at
    :data:`RATE`) and its monitor the server's defaults: the next stream opened plays there."""
    sink = "dfid" if rate is None else f"dfid{rate}"
    full = {**os.environ, **env}
    for command in (["set-default-sink", sink], ["set-default-source", f"{sink}.monitor"]):
        subprocess.run(["pactl", *command], env=full, check=True, capture_output=True)
