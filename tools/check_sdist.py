"""Holds the sdist, built on a machine without Rust, to failing at once in one line.

    tools/without_rust.sh python tools/check_sdist.py dist

Runs ``pip wheel`` on the sdist (nothing is installed) and checks that it fails within
``LIMIT_S``, that dfid's line naming the Rust version is in pip's output, and that no
toolchain was downloaded and nothing was compiled. Exits 1 with what went wrong.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "build_backend"))
from dfid_build import rust_version_needed  # noqa: E402  (the backend's own reading)

LIMIT_S = 120.0
NOT_WANTED = ("Compiling", "puccinialin", "rustup-init", "info: downloading", "Installing rust")


def main(folder: str) -> int:
    if shutil.which("cargo") or shutil.which("rustc"):
        print("check_sdist: run it without Rust on PATH (tools/without_rust.sh)", file=sys.stderr)
        return 1
    sdists = sorted(Path(folder).glob("dfid-*.tar.gz"))
    if len(sdists) != 1:
        print(f"check_sdist: {len(sdists)} sdists in {folder}, not one", file=sys.stderr)
        return 1
    expected = f"needs Rust {rust_version_needed(Path(__file__).resolve().parents[1])} or newer"
    with tempfile.TemporaryDirectory() as out:
        start = time.monotonic()
        done = subprocess.run(
            [sys.executable, "-m", "pip", "wheel", "--no-deps", "--wheel-dir", out, str(sdists[0])],
            capture_output=True,
            text=True,
            timeout=10 * LIMIT_S,
            check=False,
        )
        took = time.monotonic() - start
    said = done.stdout + done.stderr
    problems = []
    if done.returncode == 0:
        problems.append("pip built a wheel from the sdist without Rust")
    if took > LIMIT_S:
        problems.append(f"it took {took:.0f} s to fail (limit {LIMIT_S:.0f} s)")
    if expected not in said:
        problems.append(f"pip's output does not say '{expected}'")
    problems += [f"pip's output has '{word}'" for word in NOT_WANTED if word in said]
    ours = [line.strip() for line in said.splitlines() if expected in line]
    if problems:
        for problem in problems:
            print(f"check_sdist: {problem}", file=sys.stderr)
        print(said[-3000:], file=sys.stderr)
        return 1
    print(f"check_sdist: refused in {took:.1f} s: {ours[0]}")
    return 0


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit("usage: python tools/check_sdist.py DIST_FOLDER")
    sys.exit(main(sys.argv[1]))
