"""dfid's build backend: maturin's, after a check that Rust is there.

Building dfid from source (the sdist, a git checkout) compiles its Rust core. Without
``cargo`` and ``rustc`` on PATH, maturin would download a Rust toolchain (about 1 GB) and
build for minutes; an offline lab PC would fail only after a long wait. This backend stops at
once instead, with one line naming the Rust version needed and pointing to the wheel.
"""

from __future__ import annotations

import re
import shutil
import subprocess
import tomllib
from pathlib import Path
from typing import Any

__all__ = [
    "build_editable",
    "build_sdist",
    "build_wheel",
    "get_requires_for_build_editable",
    "get_requires_for_build_sdist",
    "get_requires_for_build_wheel",
    "prepare_metadata_for_build_editable",
    "prepare_metadata_for_build_wheel",
]


def rust_version_needed(root: Path = Path()) -> str:
    """The workspace's ``rust-version`` (the oldest Rust that builds dfid), e.g. ``"1.85"``."""
    with (root / "Cargo.toml").open("rb") as f:
        return str(tomllib.load(f)["workspace"]["package"]["rust-version"])


def _version(text: str) -> tuple[int, ...] | None:
    found = re.search(r"(\d+)\.(\d+)(?:\.(\d+))?", text)
    return tuple(int(part or 0) for part in found.groups()) if found else None


def rust_problem(root: Path = Path()) -> str | None:
    """Why this machine cannot build dfid's Rust core, in one line; None when it can."""
    needed = rust_version_needed(root)
    install = (
        f"dfid: building dfid from source needs Rust {needed} or newer (cargo and rustc on "
        "PATH, e.g. from https://rustup.rs)"
    )
    wheel = "or install a wheel instead: pip install dfid-<version>-cp311-abi3-<platform>.whl"
    missing = [tool for tool in ("cargo", "rustc") if shutil.which(tool) is None]
    if missing:
        return f"{install}; {' and '.join(missing)} not found: install Rust {needed}+, {wheel}"
    rustc = shutil.which("rustc")
    assert rustc is not None
    try:
        said = subprocess.run(
            [rustc, "--version"], capture_output=True, text=True, timeout=30, check=True
        ).stdout
    except (OSError, subprocess.SubprocessError) as exc:
        return f"{install}; `rustc --version` failed ({exc}): mend Rust, {wheel}"
    found, wanted = _version(said), _version(needed)
    if found is None or wanted is None or found < wanted:
        return f"{install}; found {said.strip() or 'no version'}: update Rust, {wheel}"
    return None


def _check_rust() -> Any:
    """maturin's backend, once Rust is known to be there (else one line, and exit 1)."""
    problem = rust_problem()
    if problem is not None:
        raise SystemExit(problem)
    import maturin

    return maturin


def get_requires_for_build_sdist(config_settings: dict[str, Any] | None = None) -> list[str]:
    import maturin

    return maturin.get_requires_for_build_sdist(config_settings)


def build_sdist(sdist_directory: str, config_settings: dict[str, Any] | None = None) -> str:
    import maturin

    return maturin.build_sdist(sdist_directory, config_settings)


def get_requires_for_build_wheel(config_settings: dict[str, Any] | None = None) -> list[str]:
    return _check_rust().get_requires_for_build_wheel(config_settings)


def get_requires_for_build_editable(config_settings: dict[str, Any] | None = None) -> list[str]:
    return _check_rust().get_requires_for_build_editable(config_settings)


def prepare_metadata_for_build_wheel(
    metadata_directory: str, config_settings: dict[str, Any] | None = None
) -> str:
    return _check_rust().prepare_metadata_for_build_wheel(metadata_directory, config_settings)


def prepare_metadata_for_build_editable(
    metadata_directory: str, config_settings: dict[str, Any] | None = None
) -> str:
    return _check_rust().prepare_metadata_for_build_editable(metadata_directory, config_settings)


def build_wheel(
    wheel_directory: str,
    config_settings: dict[str, Any] | None = None,
    metadata_directory: str | None = None,
) -> str:
    return _check_rust().build_wheel(wheel_directory, config_settings, metadata_directory)


def build_editable(
    wheel_directory: str,
    config_settings: dict[str, Any] | None = None,
    metadata_directory: str | None = None,
) -> str:
    return _check_rust().build_editable(wheel_directory, config_settings, metadata_directory)
