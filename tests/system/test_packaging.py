"""The build backend's check for Rust (build_backend/dfid_build.py): a source build without
Rust, or with one too old, stops with one line naming the version needed; with Rust it
goes on to maturin. The wheel itself is checked by `make test-wheel` (tools/check_wheel.py,
tools/check_sdist.py), which runs this suite against it."""

from __future__ import annotations

import importlib.util
import os
import stat
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def backend():
    spec = importlib.util.spec_from_file_location(
        "dfid_build", ROOT / "build_backend" / "dfid_build.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _tools(folder: Path, version: str | None) -> str:
    """A PATH with fake ``cargo`` and ``rustc`` (``rustc --version`` says ``version``), or
    with neither when ``version`` is None."""
    folder.mkdir(exist_ok=True)
    if version is not None:
        for tool in ("cargo", "rustc"):
            script = folder / tool
            script.write_text(f"#!/bin/sh\necho '{tool} {version} (fake 2026-01-01)'\n")
            script.chmod(script.stat().st_mode | stat.S_IEXEC)
    return str(folder)


def test_the_version_needed_is_the_workspaces(backend):
    with open(ROOT / "Cargo.toml", "rb") as f:
        needed = tomllib.load(f)["workspace"]["package"]["rust-version"]
    assert backend.rust_version_needed(ROOT) == needed


@pytest.mark.skipif(os.name == "nt", reason="shell scripts stand for the tools")
@pytest.mark.parametrize(
    "version,expected",
    [
        (None, "cargo and rustc not found: install Rust 1.85+"),
        ("1.70.0", "found rustc 1.70.0 (fake 2026-01-01): update Rust"),
        ("1.84.1", "found rustc 1.84.1 (fake 2026-01-01): update Rust"),
        ("1.85.0", None),
        ("1.95.0", None),
    ],
)
def test_a_missing_or_old_rust_is_one_line_naming_the_version(
    backend, tmp_path, monkeypatch, version, expected
):
    monkeypatch.setenv("PATH", _tools(tmp_path / "bin", version))
    problem = backend.rust_problem(ROOT)
    if expected is None:
        assert problem is None
        return
    assert "\n" not in problem
    assert problem.startswith("dfid: building dfid from source needs Rust 1.85 or newer")
    assert expected in problem and "install a wheel instead" in problem


@pytest.mark.skipif(os.name == "nt", reason="shell scripts stand for the tools")
def test_every_wheel_hook_stops_before_maturin_without_rust(backend, tmp_path, monkeypatch):
    monkeypatch.setenv("PATH", _tools(tmp_path / "bin", None))
    monkeypatch.chdir(ROOT)
    hooks = [
        lambda: backend.get_requires_for_build_wheel(),
        lambda: backend.get_requires_for_build_editable(),
        lambda: backend.prepare_metadata_for_build_wheel(str(tmp_path)),
        lambda: backend.prepare_metadata_for_build_editable(str(tmp_path)),
        lambda: backend.build_wheel(str(tmp_path)),
        lambda: backend.build_editable(str(tmp_path)),
    ]
    for hook in hooks:
        with pytest.raises(SystemExit, match=r"needs Rust 1\.85 or newer"):
            hook()
