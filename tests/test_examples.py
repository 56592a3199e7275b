"""Every example script imports what it uses (run without its main: no long computation)."""

from __future__ import annotations

import runpy
from pathlib import Path

import pytest

EXAMPLES = sorted((Path(__file__).resolve().parents[1] / "examples").glob("*.py"))


@pytest.mark.parametrize("path", EXAMPLES, ids=[p.stem for p in EXAMPLES])
def test_an_example_loads(path):
    namespace = runpy.run_path(str(path), run_name="example_under_test")
    assert callable(namespace.get("main")), f"{path.name} has no main()"
