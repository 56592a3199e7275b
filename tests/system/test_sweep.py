"""dfid sweep: grids of campaigns on dask.distributed, against the same points run serially."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import textwrap
import time
import tomllib
from pathlib import Path

import numpy as np
import pytest

from dfid.campaign import ConfigError, dumps
from dfid.campaign import sweep as sweeps
from dfid.cli import main

from conftest import popen_with_ctrl_c

CAMPAIGN = """
[campaign.rig]
bench = "linear"
[campaign.target]
lap = true
[campaign.model]
taps = 300
[campaign.method]
name = "newton"
[campaign.run]
iterations = 4
"""

#: A rig that takes 0.15 s a run, so that a worker can be killed in the middle of a campaign.
SLOW_RIG = """
import time

from dfid import benches
from dfid.rig import StandIn


class Slow(StandIn):
    def __init__(self, rig):
        super().__init__(rig)
        self.rig = rig

    def run(self, drive):
        time.sleep(0.15)
        return self.rig.run(drive)


def make():
    return Slow(benches.BENCHES["linear"].make())
"""


def _write(folder: Path, text: str, name: str = "s.toml") -> Path:
    path = folder / name
    path.write_text(textwrap.dedent(text))
    return path


def _slow_sweep(folder: Path, points: int = 6) -> Path:
    """A sweep over a factory rig beside it that sleeps, with its target and drive files."""
    from dfid import benches, io, signals

    (folder / "slowrig.py").write_text(SLOW_RIG)
    rig = benches.BENCHES["linear"].make()
    target = benches.lap_target(rig, 3)[:8000]
    io.write(folder / "target.npz", io.TimeHistory(target, rig.fs))
    drive = signals.white_pink_noise(8.0, rig.fs, f1=1.0, f2=100.0, seed=2) * 400.0
    io.write(folder / "drive.npz", io.TimeHistory(drive, rig.fs))
    return _write(
        folder,
        f"""
        [campaign.rig]
        factory = "slowrig:make"
        [campaign.target]
        file = "target.npz"
        [campaign.model]
        drive = "drive.npz"
        taps = 300
        [campaign.method]
        name = "newton"
        [grid]
        "run.iterations" = {list(range(5, 5 + points))}
        """,
    )


# --- the sweep file -------------------------------------------------------------------------


def test_grid_is_a_product_and_cases_extend_it(tmp_path):
    path = _write(
        tmp_path,
        CAMPAIGN.replace("[campaign.method]\nname", "[campaign.method]\nrefine = true\nname")
        + """
        [grid]
        "target.seed" = [0, 1, 2]
        rig.snr_db = [inf, 40.0]

        [[cases]]
        method = { name = "pt" }
        "run.iterations" = 6
        """,
    )
    s = sweeps.load(path)
    assert len(s.points) == 7
    assert s.keys == ["target.seed", "rig.snr_db", "method.name", "run.iterations"]
    assert s.points[0].campaign["method"] == {"refine": True, "name": "newton"}
    assert [p.overrides for p in s.points[:2]] == [
        {"target.seed": 0, "rig.snr_db": float("inf")},
        {"target.seed": 0, "rig.snr_db": 40.0},
    ]
    pt = s.points[-1].campaign  # another method: newton's refine is not carried over
    assert pt["method"] == {"name": "pt"} and pt["run"]["iterations"] == 6
    assert pt["rig"] == {"bench": "linear"}  # the case alone, not the grid
    assert len({p.id for p in s.points}) == 7
    # The ids are the campaigns': the same sweep read again names the same folders.
    assert [p.id for p in sweeps.load(path).points] == [p.id for p in s.points]


def test_combine_product_multiplies_cases_by_the_grid(tmp_path):
    path = _write(
        tmp_path,
        CAMPAIGN
        + """
        [sweep]
        combine = "product"
        [grid]
        "target.seed" = [0, 1]
        [[cases]]
        "method.name" = "pt"
        [[cases]]
        "method.name" = "newton"
        "method.refine" = false
        """,
    )
    s = sweeps.load(path)
    assert [(p.campaign["method"], p.campaign["target"]["seed"]) for p in s.points] == [
        ({"name": "pt"}, 0),
        ({"name": "pt"}, 1),
        ({"name": "newton", "refine": False}, 0),
        ({"name": "newton", "refine": False}, 1),
    ]


@pytest.mark.parametrize(
    ("extra", "words"),
    [
        ('[grid]\n"method.name" = ["newton", "nope"]', ["point 1", "method.name=nope", "nope"]),
        ('[grid]\n"run.iterations" = 3', ["[grid]", "non-empty list"]),
        ('[grid]\n"run.iterations" = []', ["non-empty list"]),
        ('[grid]\n"rigg.bench" = ["linear"]', ["rigg.bench", "names no campaign table"]),
        ('[grid]\n"run.iterations" = [3, 3]', ["points 0 and 1 are the same campaign"]),
        ('[sweep]\ncombine = "zip"', ["combine"]),
        ('[sweep]\nname2 = "x"', ["unknown key"]),
        ("[extra]\na = 1", ["unknown table"]),
        ('[grid]\n"run.tol_db" = [-50.0, "low"]', ["point 1", "tol_db"]),
    ],
)
def test_every_point_is_checked_before_anything_runs(tmp_path, extra, words):
    path = _write(tmp_path, CAMPAIGN + extra)
    with pytest.raises(ConfigError) as info:
        sweeps.load(path)
    for word in words:
        assert word in str(info.value)


def test_a_sweep_needs_its_campaign(tmp_path):
    with pytest.raises(ConfigError, match="campaign.*missing"):
        sweeps.load(_write(tmp_path, '[grid]\n"run.iterations" = [3]'))


def test_campaign_toml_reads_back_as_the_campaign():
    campaign = {
        "rig": {"bench": "random_mimo", "options": {"n_outputs": 2, "n_inputs": 2, "order": 4}},
        "target": {"file": 'a "quoted" name.npz', "prepare": {"band": [1.0, 50.0]}},
        "model": {"taps": 300, "compare": ["lms"]},
        "method": {"name": "newton", "refine": True},
        "run": {"iterations": 3, "tol_db": -60.5, "slices": [[0.0, 1.5]]},
    }
    assert tomllib.loads(dumps(campaign)) == campaign
    noisy = {"rig": {"bench": "linear", "snr_db": float("inf")}}
    assert tomllib.loads(dumps(noisy)) == noisy


# --- one point, serially -------------------------------------------------------------------


def _task(s, point, out: Path) -> dict:
    return sweeps.cluster._task(s, point, out, None)


def test_a_point_is_the_campaign_dfid_replicate_runs(tmp_path):
    """run_point's session equals `dfid replicate` on the campaign it writes as TOML."""
    s = sweeps.load(_write(tmp_path, CAMPAIGN + '[grid]\n"target.seed" = [4]'))
    point = s.points[0]
    row = sweeps.run_point(_task(s, point, tmp_path / "sweep"))
    assert row["status"] == "finished" and row["runs"] == 4 and row["attempts"] == 1
    toml = tmp_path / "one.toml"
    toml.write_text(dumps(point.campaign))
    with sweeps.point._one_thread():  # as a worker runs it: one thread (Newton's CG stops on a
        # tolerance, so another thread count's rounding can end it an iteration apart)
        assert main(["replicate", str(toml), "--session", str(tmp_path / "one"), "-q"]) == 0
    from dfid.campaign import Session

    one = Session.open(tmp_path / "one")
    mine = Session.open(tmp_path / "sweep" / point.id)
    for run in range(4):
        np.testing.assert_array_equal(mine.drive(run).data, one.drive(run).data)
    assert row["nee_db"] == [[float(v) for v in r["metrics"]["nee_db"]] for r in one.runs]
    worst = [max(h) for h in row["nee_db"]]
    assert row["final_nee_db"] == worst[-1] and row["best_nee_db"] == min(worst)
    assert row["runs_to_tol"] is None  # no tolerance in this sweep
    # Finished: a second call does nothing and returns what the first wrote.
    again = sweeps.run_point(_task(s, point, tmp_path / "sweep"))
    assert again == json.loads((tmp_path / "sweep/points" / f"{point.id}.json").read_text())
    assert again["attempts"] == 1


def test_a_point_with_a_damaged_run_file_is_not_finished(tmp_path):
    """A finished point whose run file was changed afterwards: the sweep does not count it
    finished (nor take its row as it is), and the point says it is damaged and what to do."""
    s = sweeps.load(_write(tmp_path, CAMPAIGN + '[grid]\n"run.iterations" = [2]'))
    point, out = s.points[0], tmp_path / "sweep"
    assert sweeps.run_point(_task(s, point, out))["status"] == "finished"
    assert sweeps.cluster._done(out, point)
    run_file = out / point.id / "runs" / "run-0001.npz"
    data = bytearray(run_file.read_bytes())
    data[-200] ^= 0xFF
    run_file.write_bytes(bytes(data))
    assert not sweeps.cluster._done(out, point)
    row = sweeps.run_point(_task(s, point, out))
    assert row["status"] == "damaged" and "checksum" in row["message"]
    assert f"remove {out / point.id}" in row["message"]
    assert row["attempts"] == 2 and row["runs"] == 2
    assert json.loads((out / "points" / f"{point.id}.json").read_text())["status"] == "damaged"


def test_runs_to_tolerance_and_the_noise_free_nee(tmp_path):
    s = sweeps.load(
        _write(
            tmp_path,
            CAMPAIGN + '[sweep]\ntol_db = -50.0\n[grid]\n"rig.snr_db" = [inf, 40.0]',
        )
    )
    clean, noisy = (sweeps.run_point(_task(s, p, tmp_path / "out")) for p in s.points)
    worst = [max(h) for h in clean["nee_db"]]
    assert clean["runs_to_tol"] == next(i for i, w in enumerate(worst) if w <= -50.0)
    assert clean["clean_nee_db"] is None
    # 40 dB of noise hides the drive's quality: played on the clean bench it is far better.
    assert noisy["final_nee_db"] > -42.0
    assert noisy["clean_nee_db"] < noisy["final_nee_db"] - 8.0


def test_a_point_that_fails_is_recorded_failed(tmp_path):
    path = _write(
        tmp_path,
        CAMPAIGN.replace("[campaign.target]\nlap = true", '[campaign.target]\nfile = "missing.npz"')
        + '[grid]\n"run.iterations" = [2]',
    )
    s = sweeps.load(path)
    row = sweeps.run_point(_task(s, s.points[0], tmp_path / "out"))
    assert row["status"] == "failed" and "missing.npz" in row["message"]
    assert not (tmp_path / "out" / s.points[0].id / "manifest.json").exists()


# --- on dask.distributed -------------------------------------------------------------------

dask_distributed = pytest.importorskip("distributed")


def _serial(s, out: Path) -> dict:
    """Every point of ``s`` run in this process, one after the other."""
    return {p.id: sweeps.run_point(_task(s, p, out)) for p in s.points}


def _same(row: dict, serial: dict) -> None:
    for key in ("status", "runs", "rejected", "nee_db", "accepted", "final_nee_db", "trac"):
        assert row[key] == serial[key], key


def _csv(path: Path) -> list[dict]:
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


@pytest.mark.slow
def test_local_cluster_of_two_workers_equals_the_serial_run(tmp_path):
    path = _write(
        tmp_path,
        CAMPAIGN + '[sweep]\ntol_db = -50.0\n[grid]\n"target.seed" = [0, 1]\n'
        '"method.name" = ["newton", "pt"]',
    )
    s = sweeps.load(path)
    before = dict(os.environ)
    rows = sweeps.run(s, tmp_path / "out", workers=2, progress=False)
    assert dict(os.environ) == before  # dask's nannies set OMP_NUM_THREADS=1 and more here
    serial = _serial(s, tmp_path / "serial")
    assert [r["point"] for r in rows] == [p.id for p in s.points]
    for row in rows:
        _same(row, serial[row["point"]])
    assert len({r["worker"] for r in rows}) == 2  # both workers took points
    table = _csv(tmp_path / "out" / "results.csv")
    assert [r["point"] for r in table] == [p.id for p in s.points]
    assert list(table[0])[:3] == ["target.seed", "method.name", "point"]
    assert {r["status"] for r in table} == {"finished"}
    assert float(table[0]["final_nee_db"]) == rows[0]["final_nee_db"]
    pq = pytest.importorskip("pyarrow.parquet")
    parquet = pq.read_table(tmp_path / "out" / "results.parquet").to_pylist()
    assert [r["point"] for r in parquet] == [p.id for p in s.points]
    assert parquet[1]["runs_to_tol"] == rows[1]["runs_to_tol"]
    # The same sweep again: every point finished, nothing runs (no cluster either).
    stamp = {p.id: (tmp_path / "out/points" / f"{p.id}.json").stat().st_mtime_ns for p in s.points}
    again = sweeps.run(s, tmp_path / "out", workers=2, progress=False)
    assert [r["attempts"] for r in again] == [1] * 4
    assert stamp == {
        p.id: (tmp_path / "out/points" / f"{p.id}.json").stat().st_mtime_ns for p in s.points
    }
    # The study report: a line per method, medians over the seeds.
    assert main(["report", str(tmp_path / "out")]) == 0
    summary = (tmp_path / "out/report/summary.md").read_text()
    assert "| all points | newton | 2 |" in summary and "| all points | pt | 2 |" in summary
    assert "over `target.seed`" in summary
    if sweeps_plot_available():
        assert (tmp_path / "out/report/nee_per_run.png").stat().st_size > 10_000
        assert (tmp_path / "out/report/runs_to_tol.png").exists()
        assert "![nee_per_run](nee_per_run.png)" in summary
    # The same study as one page, its figures inside.
    assert main(["report", str(tmp_path / "out"), "--html", "--out", str(tmp_path / "h")]) == 0
    assert [p.name for p in (tmp_path / "h").iterdir()] == ["report.html"]
    page = (tmp_path / "h" / "report.html").read_text()
    assert "<title>dfid study" in page and "<td>newton</td>" in page
    assert ('<figure id="nee_per_run">' in page) == sweeps_plot_available()


def test_the_local_cluster_takes_no_client_but_its_own(tmp_path):
    """Over TLS with certificates of its own: a client without them (plain TCP, or TLS with
    another authority's certificate) cannot connect and hand the workers code."""
    import socket
    import ssl

    with sweeps.cluster._client(None, 1, lambda _: None) as client:
        address = client.scheduler.address
        assert address.startswith("tls://127.0.0.1:")
        assert client.run(os.getpid)  # its own client is served
        with pytest.raises(OSError):
            dask_distributed.Client(address.replace("tls://", "tcp://"), timeout="3s")
        # An intruder that trusts any server still has no client certificate it signed.
        host, port = address[len("tls://") :].rsplit(":", 1)
        intruder = ssl.SSLContext(ssl.PROTOCOL_TLS_CLIENT)
        intruder.check_hostname, intruder.verify_mode = False, ssl.CERT_NONE
        with socket.create_connection((host, int(port)), timeout=5) as raw:
            with pytest.raises(ssl.SSLError):  # the server hangs up: no certificate
                with intruder.wrap_socket(raw) as tls:
                    tls.sendall(b"\0" * 8)
                    tls.recv(8)


def sweeps_plot_available() -> bool:
    from dfid import plot

    return plot.available()


def _start_cluster(
    tmp_path: Path, workers: int, preload: Path | None = None
) -> tuple[subprocess.Popen, list, str]:
    """A dask scheduler and ``workers`` workers (no nanny: a killed worker stays dead), as
    separate processes on 127.0.0.1; the first runs ``preload`` as it starts."""
    info = tmp_path / "scheduler.json"
    env = {**os.environ, "DFID_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}
    common = ["--no-dashboard"]
    scheduler = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "dask",
            "scheduler",
            "--host",
            "127.0.0.1",
            "--port",
            "0",
            "--scheduler-file",
            str(info),
            *common,
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        env=env,
        cwd=tmp_path,
    )
    deadline = time.monotonic() + 60
    while not info.exists() and time.monotonic() < deadline:
        time.sleep(0.1)
    address = json.loads(info.read_text())["address"]
    procs = [
        subprocess.Popen(
            [
                sys.executable,
                "-m",
                "dask",
                "worker",
                "--scheduler-file",
                str(info),
                "--nthreads",
                "1",
                "--no-nanny",
                "--host",
                "127.0.0.1",
                *common,
                *(["--preload", str(preload)] if preload is not None and i == 0 else []),
            ],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            env=env,
            cwd=tmp_path,
        )
        for i in range(workers)
    ]
    return scheduler, procs, address


def _command(path: Path, out: Path, *extra: str) -> list[str]:
    """``dfid sweep PATH --out OUT ... -q`` in a process of its own."""
    return [sys.executable, "-m", "dfid", "sweep", str(path), "--out", str(out), *extra, "-q"]


def _stop(*procs) -> None:
    for p in procs:
        if p.poll() is None:
            p.kill()
        p.wait(timeout=30)


@pytest.mark.slow
def test_a_worker_killed_mid_sweep_loses_and_doubles_nothing(tmp_path):
    """A 6-point sweep on an external scheduler with 2 workers; one worker is SIGKILLed while
    a point is halfway through its campaign. Every point ends once, equal to its serial run."""
    path = _slow_sweep(tmp_path)
    s = sweeps.load(path)
    scheduler, workers, address = _start_cluster(tmp_path, 2)
    try:
        client = dask_distributed.Client(address, timeout="30s")
        client.wait_for_workers(2, timeout=60)
        pids = client.run(os.getpid)
        out = tmp_path / "out"
        sweep = subprocess.Popen(
            _command(path, out, "--scheduler", address),
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        killed = None
        deadline = time.monotonic() + 120
        while killed is None and time.monotonic() < deadline and sweep.poll() is None:
            for addr, keys in client.processing().items():
                for key in keys:
                    pid_ = str(key).split("-")[2]
                    manifest = out / pid_ / "manifest.json"
                    if manifest.exists():
                        runs = len(json.loads(manifest.read_text())["runs"])
                        if runs >= 2:
                            os.kill(pids[addr], signal.SIGKILL)
                            killed = (pid_, runs)
                            break
                if killed:
                    break
            time.sleep(0.05)
        assert killed is not None, "no point was caught halfway"
        stdout, stderr = sweep.communicate(timeout=300)
        assert sweep.returncode == 0, stderr
        client.close()
    finally:
        _stop(*workers, scheduler)
    table = _csv(out / "results.csv")
    assert sorted(r["point"] for r in table) == sorted(p.id for p in s.points)  # none doubled
    assert {r["status"] for r in table} == {"finished"}
    rows = {r["point"]: r for r in sweeps.results(s, out)}
    serial = _serial(s, tmp_path / "serial")
    for pid_, row in rows.items():
        _same(row, serial[pid_])
    from dfid.campaign import Session

    resumed = Session.open(out / killed[0])
    assert [r["run"] for r in resumed.runs] == list(range(rows[killed[0]]["runs"]))
    assert len(list((out / killed[0] / "runs").glob("run-*.npz"))) == len(resumed.runs)


@pytest.mark.slow
def test_a_worker_that_dies_while_it_is_checked_leaves_the_others_to_sweep(tmp_path):
    """One of two workers dies the moment the sweep asks it which dfid it runs: the sweep
    says so in one line and finishes every point on the other."""
    path = _slow_sweep(tmp_path, points=2)
    die = tmp_path / "die_when_checked.py"
    die.write_text(
        "import os\nimport dfid.campaign.sweep.cluster as cluster\n"
        "cluster._version = lambda: os._exit(1)\n"
    )
    scheduler, workers, address = _start_cluster(tmp_path, 2, preload=die)
    try:
        client = dask_distributed.Client(address, timeout="30s")
        client.wait_for_workers(2, timeout=60)
        client.close()
        out = tmp_path / "out"
        done = subprocess.run(
            _command(path, out, "--scheduler", address),
            capture_output=True,
            text=True,
            timeout=300,
        )
    finally:
        _stop(*workers, scheduler)
    assert done.returncode == 0, done.stderr
    assert "left the cluster while they were checked" in done.stderr
    assert "Traceback" not in done.stderr
    assert {r["status"] for r in _csv(out / "results.csv")} == {"finished"}
    assert workers[0].returncode == 1  # it did die


def test_an_unreachable_scheduler_is_one_error_line(tmp_path, capsys, monkeypatch):
    from dfid.campaign.sweep import cluster

    monkeypatch.setattr(cluster, "CONNECT_TIMEOUT", "1s")  # the same path, 9 s sooner
    path = _write(tmp_path, CAMPAIGN + '[grid]\n"target.seed" = [0]')
    code = main(
        ["sweep", str(path), "--out", str(tmp_path / "o"), "--scheduler", "tcp://127.0.0.1:9", "-q"]
    )
    err = capsys.readouterr().err
    assert code == 2
    assert err.count("\n") == 1 and "cannot reach the dask scheduler at tcp://127.0.0.1:9" in err


@pytest.mark.slow
def test_ctrl_c_stops_the_sweep_and_the_same_command_goes_on(tmp_path):
    path = _slow_sweep(tmp_path, points=4)
    s = sweeps.load(path)
    out = tmp_path / "out"
    command = _command(path, out, "--workers", "2")
    sweep = popen_with_ctrl_c(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        manifests = list(out.glob("*/manifest.json"))
        if any(len(json.loads(m.read_text())["runs"]) >= 2 for m in manifests):
            break
        time.sleep(0.05)
    sweep.send_signal(signal.SIGINT)
    stdout, stderr = sweep.communicate(timeout=120)
    assert sweep.returncode == 130, stderr
    assert "run the same command again" in stdout
    statuses = {r["status"] for r in _csv(out / "results.csv")}
    assert "stopped" in statuses, statuses  # the points running at the Ctrl-C stopped
    done = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    rows = {r["point"]: r for r in sweeps.results(s, out)}
    serial = _serial(s, tmp_path / "serial")
    for pid_, row in rows.items():
        _same(row, serial[pid_])


def test_the_command_refuses_what_it_cannot_do(tmp_path, capsys):
    path = _write(tmp_path, CAMPAIGN + '[grid]\n"target.seed" = [0]')
    # --workers sizes a local cluster only.
    assert main(["sweep", str(path), "--scheduler", "tcp://127.0.0.1:9", "--workers", "2"]) == 2
    assert "--workers sizes the local cluster" in capsys.readouterr().err
    # A campaign's session is not a sweep's folder.
    session = tmp_path / "session"
    toml = tmp_path / "one.toml"
    toml.write_text(dumps(sweeps.load(path).points[0].campaign))
    assert main(["replicate", str(toml), "--session", str(session), "-q"]) == 0
    capsys.readouterr()
    assert main(["sweep", str(path), "--out", str(session), "-q"]) == 2
    assert "is a campaign session" in capsys.readouterr().err
    # A second sweep in a folder another one is running in.
    out = tmp_path / "out"
    out.mkdir()
    with sweeps.cluster._holding(out):
        assert main(["sweep", str(path), "--out", str(out), "-q"]) == 2
    assert "another dfid sweep is running" in capsys.readouterr().err
    # A damaged record: one line from dfid report.
    (out / "sweep.toml").write_text(path.read_text())
    (out / "sweep.json").write_text("{")
    assert main(["report", str(out)]) == 2
    assert "sweep.json is damaged" in capsys.readouterr().err
    # And from dfid sweep, which says how to go on.
    assert main(["sweep", str(path), "--out", str(out), "-q"]) == 2
    err = capsys.readouterr().err
    assert "sweep.json is damaged" in err and "delete it, then run the same command" in err


@pytest.mark.slow
def test_a_failing_point_does_not_stop_the_others(tmp_path, capsys):
    path = _write(
        tmp_path,
        CAMPAIGN
        + """
        [grid]
        "target.seed" = [0]
        [[cases]]
        target = { file = "missing.npz" }
        """,
    )
    out = tmp_path / "out"
    assert main(["sweep", str(path), "--out", str(out), "--workers", "1", "-q"]) == 3
    printed = capsys.readouterr().out
    assert "2 points: 1 failed, 1 finished" in printed and "run the same command again" in printed
    rows = {r["status"]: r for r in _csv(out / "results.csv")}
    assert "missing.npz" in rows["failed"]["message"]
    assert rows["finished"]["runs"] == "4"


def test_the_shipped_study_is_a_valid_sweep():
    s = sweeps.load(Path(__file__).resolve().parents[2] / "examples/sweeps/robustness.toml")
    assert len(s.points) == 4 * 4 * 20 * 2 and s.tol_db == -50.0
    budgets = {p.campaign["method"]["name"]: p.campaign["run"]["iterations"] for p in s.points}
    assert budgets == {"newton": 21, "pt": 101}


def test_a_grid_reaches_into_a_benchs_options(tmp_path):
    path = _write(
        tmp_path,
        """
        [campaign.rig]
        bench = "random_mimo"
        options = { n_outputs = 2, n_inputs = 2, order = 4 }
        [campaign.target]
        lap = true
        [grid]
        rig.options.order = [2, 6]
        """,
    )
    rigs = [p.campaign["rig"] for p in sweeps.load(path).points]
    assert rigs == [
        {"bench": "random_mimo", "options": {"n_outputs": 2, "n_inputs": 2, "order": k}}
        for k in (2, 6)
    ]


def test_without_dask_a_sweep_makes_nothing_and_says_what_to_install(tmp_path, monkeypatch, capsys):
    import builtins

    real = builtins.__import__

    def no_dask(name, *args, **kwargs):
        if name == "distributed" or name.startswith("distributed."):
            raise ImportError(name)
        return real(name, *args, **kwargs)

    path = _write(tmp_path, CAMPAIGN + '[grid]\n"target.seed" = [1, 2]')
    monkeypatch.setattr(builtins, "__import__", no_dask)
    assert main(["sweep", str(path), "--out", str(tmp_path / "out"), "-q"]) == 2
    assert "pip install 'dfid[sweep]'" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()
