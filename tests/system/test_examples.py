"""Every example script imports what it uses (run without its main: no long computation)."""

from __future__ import annotations

import runpy
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2] / "examples"
# The thesis's scripts share examples/thesis/_thesis.py, which is no script of its own.
EXAMPLES = sorted(p for p in ROOT.rglob("*.py") if not p.name.startswith("_"))


@pytest.mark.parametrize("path", EXAMPLES, ids=[str(p.relative_to(ROOT)) for p in EXAMPLES])
def test_an_example_loads(path, monkeypatch):
    monkeypatch.syspath_prepend(str(path.parent))  # as `python examples/.../x.py` has it
    namespace = runpy.run_path(str(path), run_name="example_under_test")
    assert callable(namespace.get("main")), f"{path.name} has no main()"
