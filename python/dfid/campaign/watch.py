"""A live page of a session: ``dfid watch SESSION`` (and ``dfid replicate ... --watch``)
serves, on 127.0.0.1 by default, a page that shows each run within about a second of its
being recorded: the NEE of every output per run against the tolerance, which runs were
rejected, clipped or aborted, and the session's status.

The server reads the session's ``manifest.json`` and nothing else. It answers three fixed
paths (the page, its script, and the state as JSON), none of them a file of the folder, so
no request reaches a file outside the session (nor inside it: the runs' files are not
served). It writes nothing, runs nothing it reads, and a session another process is writing
is fine (its manifest is replaced whole, never written in place).
"""

from __future__ import annotations

import ipaddress
import json
import sys
import threading
from functools import partial
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path

from ..exceptions import ParameterError, SessionError
from .session.manifest import _read_manifest

__all__ = ["DEFAULT_PORT", "LOOPBACK", "Watch", "is_loopback", "serve"]

#: Where the page is served unless told otherwise: this machine only.
LOOPBACK = "127.0.0.1"
DEFAULT_PORT = 8765
#: How often the page asks for the state (ms): a run shows at most this late, plus a fetch.
POLL_MS = 1000


def is_loopback(host: str) -> bool:
    """Whether ``host`` is reachable from this machine only.

    Parameters
    ----------
    host : str
        An address or ``localhost``.
    """
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


class Watch:
    """The live page of the session in ``folder``, served until :meth:`close`.

    Parameters
    ----------
    folder : path
        A session folder (one being written is fine).
    host : str
        The interface to listen on (default :data:`LOOPBACK`; anything else lets other
        machines read the runs).
    port : int
        0 picks a free port (:attr:`url` tells which).

    Raises
    ------
    SessionError
        ``folder`` holds no readable session.
    ParameterError
        The port is taken, or the host cannot be listened on.
    """

    def __init__(self, folder, host: str = LOOPBACK, port: int = DEFAULT_PORT) -> None:
        self.folder = Path(folder)
        self._key: tuple[int, int] | None = None
        self._state = b""
        self._lock = threading.Lock()
        self.state()  # not a session: refused now, not on the first request
        try:
            self.server = ThreadingHTTPServer((host, int(port)), partial(_Handler, self))
        except (OSError, OverflowError) as exc:  # taken, no such interface, out of range
            why = getattr(exc, "strerror", None) or exc
            raise ParameterError(
                f"cannot serve on {host}:{port} ({why}): give another --port"
            ) from None
        self.server.daemon_threads = True
        self._thread: threading.Thread | None = None

    @property
    def url(self) -> str:
        """The page's address."""
        host, port = self.server.server_address[:2]
        return f"http://{host!s}:{port}/"

    def state(self) -> bytes:
        """The session as the page shows it, JSON: read again only when the manifest
        changed (its modification time or size)."""
        path = self.folder / "manifest.json"
        try:
            st = path.stat()
        except FileNotFoundError:
            raise SessionError(f"{self.folder} holds no session (no manifest.json)") from None
        key = (st.st_mtime_ns, st.st_size)
        with self._lock:
            if key != self._key:
                summary = _summary(self.folder, _read_manifest(self.folder))
                self._state = json.dumps(summary).encode()
                self._key = key
            return self._state

    def start(self) -> Watch:
        """Serve in a background thread; returns itself."""
        self._thread = threading.Thread(
            target=self.server.serve_forever, name="dfid-watch", daemon=True
        )
        self._thread.start()
        return self

    def serve(self) -> None:
        """Serve in this thread until :meth:`close` (or Ctrl-C)."""
        self.server.serve_forever(poll_interval=0.5)

    def close(self) -> None:
        """Stop serving and free the port."""
        if self._thread is not None:
            self.server.shutdown()
            self._thread.join()
        self.server.server_close()

    def __enter__(self) -> Watch:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.close()


def serve(folder, *, host: str = LOOPBACK, port: int = DEFAULT_PORT) -> None:
    """Serve the live page of the session in ``folder`` until Ctrl-C (``dfid watch``),
    saying where on stdout, and warning on stderr when ``host`` is not this machine's.

    Parameters
    ----------
    folder : path
    host : str
    port : int
    """
    if not is_loopback(host):
        print(
            f"dfid: warning: serving on {host}: anyone who can reach this machine can read "
            "the session's runs",
            file=sys.stderr,
        )
    watch = Watch(folder, host=host, port=port)
    print(f"watching {folder} at {watch.url} (Ctrl-C stops)", flush=True)
    try:
        watch.serve()
    except KeyboardInterrupt:
        pass
    finally:
        watch.close()


def _summary(folder: Path, m: dict) -> dict:
    """What the page draws, from the manifest alone."""
    config = m.get("config") or {}
    tol = (config.get("run") or {}).get("tol_db")
    runs = []
    for r in m["runs"]:
        nee = [float(v) for v in r.get("metrics", {}).get("nee_db", [])]
        runs.append(
            {
                "run": int(r["run"]),
                "nee_db": nee,
                "worst": max(nee) if nee else None,
                "accepted": bool(r.get("accepted", True)),
                "clipped": bool(r.get("clipped", False)),
                "aborted": bool(r.get("aborted", False)),
                "level": float(r.get("level", 1.0)),
            }
        )
    return {
        "name": folder.name,
        "status": m.get("status", ""),
        "message": m.get("message", ""),
        "outputs": list(m.get("outputs", {}).get("names", [])),
        "tol_db": tol if isinstance(tol, (int, float)) else None,
        "runs": runs,
    }


class _Handler(BaseHTTPRequestHandler):
    """The three paths, read-only; anything else is 404, any other method 501."""

    server_version = "dfid-watch"

    def __init__(self, watch: Watch, *args, **kwargs) -> None:
        self.watch = watch
        super().__init__(*args, **kwargs)

    def do_GET(self) -> None:  # noqa: N802 (http.server's name)
        self._answer(body=True)

    def do_HEAD(self) -> None:  # noqa: N802
        self._answer(body=False)

    def _answer(self, body: bool) -> None:
        path = self.path.split("?", 1)[0]
        if path == "/":
            found: tuple[bytes, str] | None = (_PAGE, "text/html; charset=utf-8")
        elif path == "/app.js":
            found = (_SCRIPT, "text/javascript; charset=utf-8")
        elif path == "/state.json":
            try:
                found = (self.watch.state(), "application/json")
            except SessionError as exc:  # the folder went away: say so, and keep serving
                found = (json.dumps({"error": str(exc)}).encode(), "application/json")
        else:
            found = None
        if found is None:
            self.send_error(404, "not found")
            return
        content, kind = found
        self.send_response(200)
        self.send_header("Content-Type", kind)
        self.send_header("Content-Length", str(len(content)))
        self.send_header("Cache-Control", "no-store")
        self.send_header("X-Content-Type-Options", "nosniff")
        self.send_header(
            "Content-Security-Policy",
            "default-src 'self'; style-src 'self' 'unsafe-inline'; img-src 'self' data:",
        )
        self.end_headers()
        if body:
            self.wfile.write(content)

    def log_message(self, format: str, *args: object) -> None:  # noqa: A002
        pass  # a request a second is no news


_PAGE = b"""<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>dfid watch</title>
<meta name="viewport" content="width=device-width, initial-scale=1">
<style>
body { font: 15px/1.45 system-ui, sans-serif; margin: 2em 3em; color: #1f2328; }
h1 { font-size: 1.5em; margin: 0 0 0.2em; } #status { margin: 0 0 1em; color: #57606a; }
svg { border: 1px solid #d0d7de; background: #fff; }
table { border-collapse: collapse; margin-top: 1em; font-variant-numeric: tabular-nums; }
th, td { border: 1px solid #d0d7de; padding: 0.25em 0.6em; } td.num { text-align: right; }
tr.rejected td { color: #8c959f; } .flag { color: #bc4c00; } .lost { color: #cf222e; }
</style></head>
<body><h1>dfid session <code id="name"></code></h1>
<p id="status">waiting for the server...</p>
<svg id="chart" width="900" height="320" role="img" aria-label="NEE per run"></svg>
<table><thead id="head"></thead><tbody id="rows"></tbody></table>
<script src="/app.js"></script></body></html>
"""

_SCRIPT = (
    (
        """"use strict";
const $ = (id) => document.getElementById(id);
const SVG = "http://www.w3.org/2000/svg";
function node(tag, attrs, text) {
  const e = document.createElementNS(SVG, tag);
  for (const k in attrs) e.setAttribute(k, attrs[k]);
  if (text !== undefined) e.textContent = text;
  return e;
}
const COLOURS = ["#0969da", "#1a7f37", "#8250df", "#bf3989", "#9a6700", "#57606a"];
const colour = (c) => COLOURS[c % COLOURS.length];
function chart(s) {
  const svg = $("chart"), W = 900, H = 320, L = 56, R = 16, T = 30, B = 40;
  svg.replaceChildren();
  const runs = s.runs.filter((r) => r.worst !== null);
  if (!runs.length) return;
  const values = runs.flatMap((r) => r.nee_db).concat(s.tol_db === null ? [] : [s.tol_db]);
  let lo = Math.floor(Math.min(...values) / 10) * 10, hi = Math.ceil(Math.max(...values) / 10) * 10;
  if (hi - lo < 10) hi = lo + 10;
  const last = Math.max(1, runs[runs.length - 1].run);
  const x = (i) => L + (W - L - R) * i / last, y = (v) => T + (H - T - B) * (hi - v) / (hi - lo);
  for (let v = lo; v <= hi; v += 10) {
    svg.append(node("line", {x1: L, x2: W - R, y1: y(v), y2: y(v), stroke: "#eaeef2"}));
    svg.append(node("text", {x: L - 6, y: y(v) + 4, "text-anchor": "end", "font-size": 11}, v));
  }
  svg.append(node("text", {x: 8, y: 16, "font-size": 12}, "NEE (dB)"));
  svg.append(node("text", {x: (L + W - R) / 2, y: H - 6, "text-anchor": "middle",
    "font-size": 12}, "run"));
  const step = Math.max(1, Math.ceil(last / 20));
  for (let i = 0; i <= last; i += step) {
    svg.append(node("text", {x: x(i), y: H - B + 16, "text-anchor": "middle", "font-size": 11}, i));
  }
  if (s.tol_db !== null) {
    svg.append(node("line", {x1: L, x2: W - R, y1: y(s.tol_db), y2: y(s.tol_db),
      stroke: "#cf222e", "stroke-dasharray": "6 4"}));
  }
  const n = runs[0].nee_db.length;
  for (let c = 0; c < n; c++) {
    const pts = runs.map((r) => `${x(r.run)},${y(r.nee_db[c])}`).join(" ");
    svg.append(node("polyline", {points: pts, fill: "none", stroke: colour(c),
      "stroke-width": n > 6 ? 1 : 1.5, opacity: 0.8}));
  }
  for (const r of runs) {
    svg.append(node("circle", {cx: x(r.run), cy: y(r.worst), r: 3.5,
      fill: r.accepted ? "#1f2328" : "#fff", stroke: "#1f2328"}));
  }
}
function cell(tag, text, cls) {
  const e = document.createElement(tag);
  e.textContent = text;
  if (cls) e.className = cls;
  return e;
}
function table(s) {
  const head = document.createElement("tr");
  for (const c of ["run", "accepted", "level"]) head.append(cell("th", c));
  s.outputs.forEach((o, i) => {  // in its line's colour: the chart's legend
    const th = cell("th", `NEE ${o} (dB)`);
    th.style.color = colour(i);
    head.append(th);
  });
  head.append(cell("th", "worst (dB)"));
  $("head").replaceChildren(head);
  $("rows").replaceChildren(...s.runs.map((r) => {
    const tr = document.createElement("tr");
    tr.className = "run" + (r.accepted ? "" : " rejected");
    tr.dataset.run = r.run;
    const flags = [r.clipped ? "clipped" : "", r.aborted ? "aborted" : ""].filter(Boolean);
    const cells = [[r.run, true], [(r.accepted ? "yes" : "no") + (flags.length ? ", " : ""), false],
      [r.level.toFixed(2), true]].concat(r.nee_db.map((v) => [v.toFixed(2), true]),
      [[r.worst === null ? "" : r.worst.toFixed(2), true]]);
    cells.forEach(([text, num], i) => {
      const td = document.createElement("td");
      td.textContent = text;
      if (num) td.className = "num";
      if (i === 1 && flags.length) td.append(cell("span", flags.join(", "), "flag"));
      tr.append(td);
    });
    return tr;
  }));
}
async function tick() {
  try {
    const reply = await fetch("/state.json", {cache: "no-store"});
    const s = await reply.json();
    if (s.error) throw new Error(s.error);
    $("name").textContent = s.name;
    const tol = s.tol_db === null ? "" : `; tolerance ${s.tol_db} dB (dashed)`;
    $("status").className = "";
    $("status").textContent = `${s.status}${s.message ? ": " + s.message : ""}; ` +
      `${s.runs.length} runs recorded${tol}`;
    chart(s);
    table(s);
  } catch (e) {
    $("status").className = "lost";
    $("status").textContent = "no answer from dfid watch (" + e.message + "); trying again";
  }
  setTimeout(tick, POLL_MS);
}
tick();
"""
    )
    .replace("POLL_MS", str(POLL_MS))
    .encode()
)
