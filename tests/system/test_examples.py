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


#: A short input for each example: what its main() is run with here.
SHORT = {
    "acoustic_matrix.py": ["--runs", "2", "--seconds", "4", "--configs", "SISO"],
    "case_study_1.py": ["--runs", "1", "--bench", "linear"],
    "durability_programme.py": [
        "--minutes",
        "1",
        "--runs",
        "1",
        "--repeats",
        "2",
        "--identify",
        "20",
    ],
    "eb_termination.py": ["--runs", "1", "--bench", "mild_cubic"],
    "identify_benches.py": ["--passes", "2", "--taps", "200"],
    "mimo.py": ["--runs", "1", "--newton-runs", "1", "--plant", "2x2"],
    "seven_post.py": ["--minutes", "0.2", "--runs", "1", "--pt-runs", "1"],
    "time_slices.py": ["--runs", "1"],
    "thesis/chapter_6.py": ["--runs", "1", "--plant", "2x2"],
    "thesis/fig_2_6.py": ["--bench", "linear", "--taps", "200", "--passes", "1"],
    "thesis/fig_5_5.py": ["--runs", "4", "--out", "{tmp}"],
    "thesis/fig_6_10.py": ["--out", "{tmp}"],
    "thesis/harsh_cubic.py": ["--runs", "2"],
    "thesis/table_3_4.py": ["--bench", "linear"],
    "thesis/table_3_5.py": ["--bench", "linear"],
    "thesis/table_4_1.py": ["--runs", "1", "--bench", "linear"],
    "thesis/table_5_1.py": ["--runs", "1", "--bench", "linear"],
    "thesis/table_5_2.py": ["--runs", "1", "--bench", "linear"],
}


def test_every_example_has_a_short_input():
    assert sorted(SHORT) == sorted(str(p.relative_to(ROOT)) for p in EXAMPLES)


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(SHORT))
def test_an_example_runs_on_a_short_input(name, monkeypatch, tmp_path, capsys):
    """Every example's main() runs to its end and prints its result, so that none rots
    unnoticed behind an API change."""
    path = ROOT / name
    monkeypatch.syspath_prepend(str(path.parent))
    monkeypatch.chdir(tmp_path)  # whatever an example writes lands here
    namespace = runpy.run_path(str(path), run_name="example_under_test")
    namespace["main"]([arg.replace("{tmp}", str(tmp_path)) for arg in SHORT[name]])
    printed = capsys.readouterr().out
    assert printed.strip(), f"{name} printed nothing"
    if "{tmp}" in SHORT[name]:
        assert list(tmp_path.glob("*.png")), f"{name} wrote no figure"
