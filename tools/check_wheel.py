"""Holds what `make wheel` wrote in a folder to what a user's pip needs.

    python tools/check_wheel.py dist

Checks: one abi3 wheel and one sdist; `auditwheel show` places the wheel at manylinux_2_17
or older with no external shared library; the wheel is at most 10 MB and carries the compiled
core, the stub, ``py.typed``, the package data (the demo's campaign and speech file) and
both licences; the sdist carries the licences, the build backend and the Rust sources.
Exits 1 with one line per problem.
"""

from __future__ import annotations

import re
import subprocess
import sys
import tarfile
import zipfile
from pathlib import Path

MAX_WHEEL_BYTES = 10 * 1024 * 1024
NEWEST_GLIBC = (2, 17)
IN_WHEEL = (
    "dfid/_core.abi3.so",
    "dfid/_core.pyi",
    "dfid/py.typed",
    "dfid/data/demo.toml",
    "dfid/data/speech_12k.wav",
)
LICENCES = ("LICENSE-MIT", "LICENSE-APACHE")
IN_SDIST = (
    *LICENCES,
    "pyproject.toml",
    "build_backend/dfid_build.py",
    "Cargo.toml",
    "crates/dfid-core/src/lib.rs",
    "bindings/src/lib.rs",
    "python/dfid/__init__.py",
)


def wheel_problems(wheel: Path) -> list[str]:
    problems = []
    if "-abi3-" not in wheel.name:
        problems.append(f"{wheel.name}: not an abi3 wheel")
    size = wheel.stat().st_size
    if size > MAX_WHEEL_BYTES:
        problems.append(f"{wheel.name}: {size / 2**20:.1f} MB, over {MAX_WHEEL_BYTES / 2**20:.0f}")
    names = set(zipfile.ZipFile(wheel).namelist())
    problems += [f"{wheel.name}: has no {name}" for name in IN_WHEEL if name not in names]
    problems += [
        f"{wheel.name}: has no licence {name}"
        for name in LICENCES
        if not any(n.endswith(f".dist-info/licenses/{name}") for n in names)
    ]
    shown = subprocess.run(
        [sys.executable, "-m", "auditwheel", "show", str(wheel)],
        capture_output=True,
        text=True,
        check=False,
    )
    text = " ".join(shown.stdout.split())
    if shown.returncode != 0:
        return [*problems, f"auditwheel show failed: {' '.join(shown.stderr.split())[:300]}"]
    tag = re.search(r'following platform tag: "manylinux_(\d+)_(\d+)_x86_64"', text)
    if tag is None:
        problems.append(f"auditwheel gives no manylinux tag: {text[:300]}")
    elif (int(tag[1]), int(tag[2])) > NEWEST_GLIBC:
        problems.append(f"auditwheel: manylinux_{tag[1]}_{tag[2]}, newer than 2_17")
    if "external shared libraries" in text:
        problems.append(f"the wheel needs external shared libraries: {text[:300]}")
    return problems


def sdist_problems(sdist: Path) -> list[str]:
    with tarfile.open(sdist) as archive:
        names = {name.split("/", 1)[1] for name in archive.getnames() if "/" in name}
    return [f"{sdist.name}: has no {name}" for name in IN_SDIST if name not in names]


def main(folder: str) -> int:
    wheels = sorted(Path(folder).glob("dfid-*.whl"))
    sdists = sorted(Path(folder).glob("dfid-*.tar.gz"))
    problems = []
    if len(wheels) != 1 or len(sdists) != 1:
        problems.append(f"{folder}: {len(wheels)} wheels and {len(sdists)} sdists, not one each")
    for wheel in wheels:
        problems += wheel_problems(wheel)
    for sdist in sdists:
        problems += sdist_problems(sdist)
    for problem in problems:
        print(f"check_wheel: {problem}", file=sys.stderr)
    if not problems:
        for path in [*wheels, *sdists]:
            print(f"check_wheel: {path.name}: {path.stat().st_size / 2**20:.2f} MB, ok")
    return 1 if problems else 0


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit("usage: python tools/check_wheel.py DIST_FOLDER")
    sys.exit(main(sys.argv[1]))
