from __future__ import annotations

import subprocess
import sys

from dfid import cli


def test_demo_writes_a_report(tmp_path):
    out = tmp_path / "report"
    args = ["demo", "--bench", "linear", "--out", str(out), "--passes", "5"]
    assert cli.main([*args, "--newton-runs", "2", "--pt-runs", "3"]) == 0
    summary = (out / "summary.md").read_text()
    assert "linear bench" in summary and "| LMS |" in summary
    figures = (
        "lms_passes.png",
        "frf.png",
        "impulse_response.png",
        "validation.png",
        "replication_nee.png",
        "replication.png",
    )
    for name in figures:
        assert (out / name).stat().st_size > 10_000
    # Newton ILC inverts the linear bench's exact model in one run.
    newton = next(line for line in summary.splitlines() if line.startswith("| Newton ILC |"))
    assert float(newton.split("|")[2]) < -60
    # The linear bench is identified to the FIR truncation floor.
    row = next(line for line in summary.splitlines() if line.startswith("| least squares |"))
    assert float(row.split("|")[2]) < -60


def test_bad_arguments_exit_with_a_message(tmp_path, capsys):
    assert cli.main(["demo", "--taps", "0", "--out", str(tmp_path)]) == 2
    assert "taps" in capsys.readouterr().err


def test_module_entry_point():
    r = subprocess.run([sys.executable, "-m", "dfid", "--version"], capture_output=True, text=True)
    assert r.returncode == 0 and r.stdout.startswith("dfid ")
