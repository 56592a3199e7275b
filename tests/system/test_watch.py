"""``dfid watch SESSION``: a live page that serves three fixed paths and nothing of the
folder, writes nothing, and shows each run in a real browser within 2 s of its recording."""

from __future__ import annotations

import http.client
import json
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from test_browser import _browser
from test_report import CAMPAIGN

import dfid
from dfid import benches, cli, ident
from dfid.campaign import Session
from dfid.campaign import run as record_runs
from dfid.campaign.watch import Watch, is_loopback
from dfid.io import TimeHistory


@pytest.fixture(scope="module")
def session(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("watch")
    (folder / "camp.toml").write_text(CAMPAIGN)
    assert cli.main(["replicate", str(folder / "camp.toml"), "-q"]) == 0
    secret = folder / "secret.txt"
    secret.write_text("outside the session")
    (folder / "camp-session" / "link").symlink_to(secret)  # a link out of the folder
    return folder / "camp-session"


def _get(watch: Watch, path: str, method: str = "GET") -> tuple[int, bytes]:
    host, port = watch.server.server_address[:2]
    conn = http.client.HTTPConnection(str(host), port, timeout=5)
    try:
        conn.putrequest(method, path, skip_host=False, skip_accept_encoding=True)
        conn.endheaders()
        reply = conn.getresponse()
        return reply.status, reply.read()
    finally:
        conn.close()


def _files(folder: Path) -> dict[str, tuple[int, int]]:
    return {
        str(p.relative_to(folder)): (p.lstat().st_size, p.lstat().st_mtime_ns)
        for p in sorted(folder.rglob("*"))
    }


def test_only_the_page_its_script_and_the_state_are_served(session):
    before = _files(session)
    with Watch(session, port=0) as watch:
        for path in ("/", "/app.js", "/state.json", "/state.json?t=1"):
            assert _get(watch, path)[0] == 200, path
        # Nothing of the folder, inside it or out: traversal, absolute, encoded, a symlink.
        for path in (
            "/manifest.json",
            "/runs/run-0001.npz",
            "/link",
            "/../secret.txt",
            "/%2e%2e/secret.txt",
            "/..%2fsecret.txt",
            "/%2e%2e%2f%2e%2e%2fetc%2fpasswd",
            "//etc/passwd",
            "/etc/passwd",
            str(session / "manifest.json"),
            "/./state.json/../manifest.json",
            "/app.js/..",
        ):
            status, body = _get(watch, path)
            assert status == 404, path
            assert b"outside the session" not in body and b"root:" not in body
        assert _get(watch, "/", "POST")[0] == 501  # read-only
        assert _get(watch, "/", "DELETE")[0] == 501
        state = json.loads(_get(watch, "/state.json")[1])
    assert _files(session) == before  # nothing written, not even a lock
    manifest = json.loads((session / "manifest.json").read_text())
    assert [r["nee_db"] for r in state["runs"]] == [
        r["metrics"]["nee_db"] for r in manifest["runs"]
    ]
    assert state["status"] == "finished" and state["outputs"] == manifest["outputs"]["names"]


def test_a_folder_that_holds_no_session_is_refused_in_one_line(tmp_path, capsys):
    assert cli.main(["watch", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "holds no session" in err and "Traceback" not in err


def test_a_port_in_use_is_one_line_naming_it(session, capsys):
    with Watch(session, port=0) as first:
        port = first.server.server_address[1]
        assert cli.main(["watch", str(session), "--port", str(port)]) == 2
    err = capsys.readouterr().err
    assert f"cannot serve on 127.0.0.1:{port}" in err and "--port" in err
    for bad in ("-1", "70000"):
        assert cli.main(["watch", str(session), "--port", bad]) == 2
        assert f"cannot serve on 127.0.0.1:{bad}" in capsys.readouterr().err


def test_only_loopback_addresses_count_as_this_machine():
    assert is_loopback("127.0.0.1") and is_loopback("localhost") and is_loopback("::1")
    assert not is_loopback("0.0.0.0") and not is_loopback("192.168.1.4")
    assert not is_loopback("example.org")


class _Slow:
    """A rig that takes 0.4 s a run, as a real one takes its time."""

    def __init__(self, rig):
        self.rig = rig
        self.__dict__.update(dfid.rig.channels_of(rig))

    def run(self, drive):
        time.sleep(0.4)
        return self.rig.run(drive)


def test_each_run_shows_in_a_browser_within_2_s_of_being_recorded(tmp_path, monkeypatch):
    executable = _browser()
    sync_api = pytest.importorskip("playwright.sync_api")
    rig = benches.linear()
    drive = benches.spring_identification_drive(6.0)
    model = ident.lstsq(drive, rig.run(drive), 200, fs=rig.fs, ridge=1e-4)
    target = benches.lap_target(rig, 3)[:4000]
    folder = tmp_path / "live"
    session = Session.create(folder, rig=rig, target=TimeHistory(target, rig.fs), model=model)
    recorded: dict[int, float] = {}
    original = Session.record

    def record(self, run, *args, **kwargs):
        original(self, run, *args, **kwargs)
        recorded[run] = time.perf_counter()

    monkeypatch.setattr(Session, "record", record)
    runs = 6
    with Watch(folder, port=0) as watch, sync_api.sync_playwright() as p:
        browser = p.chromium.launch(executable_path=executable, args=["--no-sandbox"])
        try:
            page = browser.new_page()
            errors: list[str] = []
            page.on("pageerror", lambda e: errors.append(str(e)))
            page.goto(watch.url)
            worker = threading.Thread(
                target=record_runs,
                args=(session, _Slow(rig), dfid.NewtonILC(model)),
                kwargs={"iterations": runs},
            )
            worker.start()
            seen: dict[int, float] = {}
            deadline = time.perf_counter() + 60
            while len(seen) < runs and time.perf_counter() < deadline:
                shown = page.locator("tr.run").count()
                now = time.perf_counter()
                for run in range(shown):
                    seen.setdefault(run, now)
                page.wait_for_timeout(50)
            worker.join()
            status = page.locator("#status").text_content() or ""
        finally:
            browser.close()
    assert sorted(seen) == list(range(runs)) and errors == []
    late = {run: seen[run] - recorded[run] for run in range(runs)}
    print("shown after recorded (s):", {k: round(v, 3) for k, v in late.items()})
    assert max(late.values()) <= 2.0, late
    assert min(late.values()) > -0.2, late  # not shown before it was recorded
    assert f"{runs} runs recorded" in status
    assert np.isfinite(list(late.values())).all()


def test_replicate_serves_the_page_while_it_runs_and_frees_the_port(tmp_path, capsys):
    (tmp_path / "camp.toml").write_text(CAMPAIGN)
    assert cli.main(["replicate", str(tmp_path / "camp.toml"), "--watch", "0"]) == 0
    err = capsys.readouterr().err
    url = next(w for w in err.split() if w.startswith("http://127.0.0.1:"))
    port = int(url.rstrip("/").rsplit(":", 1)[1])
    with pytest.raises(OSError):  # the page went with the campaign
        http.client.HTTPConnection("127.0.0.1", port, timeout=2).request("GET", "/")


def test_dfid_watch_warns_off_this_machine_and_stops_on_ctrl_c(session):
    import signal
    import subprocess
    import sys

    from conftest import popen_with_ctrl_c

    command = [sys.executable, "-m", "dfid", "watch", str(session), "--host", "0.0.0.0"]
    proc = popen_with_ctrl_c(
        [*command, "--port", "0"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    try:
        assert proc.stdout is not None and proc.stderr is not None
        said = proc.stdout.readline()
        port = int(said.split("http://0.0.0.0:")[1].split("/")[0])
        assert _get_port(port, "/state.json") == 200
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=10) == 0
        assert "anyone who can reach this machine" in proc.stderr.read()
    finally:
        proc.kill()


def _get_port(port: int, path: str) -> int:
    conn = http.client.HTTPConnection("127.0.0.1", port, timeout=5)
    try:
        conn.request("GET", path)
        return conn.getresponse().status
    finally:
        conn.close()
