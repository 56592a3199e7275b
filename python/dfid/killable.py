"""A compiled call that cannot poll for Ctrl-C, run in a process of its own when it is long,
so that Ctrl-C stops it: the process is killed, and nothing is left computing.

faer's SVD is one call with no place to poll. :func:`call` runs a ``dfid._core`` function in
a child Python process when the work is large (the child pays about 0.15 s to start, and
loads ``dfid._core`` from the parent's file without importing the rest of dfid), and on the
caller's thread, through :func:`dfid.threads.interruptible`, when it is short: that one
returns at once on Ctrl-C and leaves at most :data:`IN_PROCESS_WORK` of work finishing in
the background. Both give the same result bit for bit: the same compiled function on the
same numbers, with the same threads (the child inherits the environment, ``DFID_THREADS``
included).

The child is sent the function's name, its arguments (numbers, or arrays in ``.npy``
form) and the parent's ``sys.path``; it sends back arrays, or an error's class and
message. Nothing is pickled either way.
"""

from __future__ import annotations

import io
import json
import os
import subprocess
import sys
import tempfile
import threading
from typing import Any

__all__ = ["IN_PROCESS_WORK", "call"]

IN_PROCESS_WORK = 2e8
"""Work (an SVD of an ``m x n`` matrix counts ``m · n · min(m, n)``) below which
:func:`call` runs on the caller's thread: about 0.1 s here (2 cores). Above it, a child
process, whose start costs about as much."""

_ERRORS = (
    "ShapeError",
    "ParameterError",
    "NonFiniteError",
    "DivergenceError",
    "SingularError",
)
_CANNOT_RUN = 3  # the child's exit status when it cannot load numpy or dfid._core


def call(name: str, *args: Any, work: float) -> Any:
    """``dfid._core.<name>(*args)``, in a child process when ``work`` is over
    :data:`IN_PROCESS_WORK` and this is the main thread (where Ctrl-C arrives).

    Parameters
    ----------
    name : str
        A function of ``dfid._core`` that returns an array or a tuple of arrays.
    *args : numpy.ndarray, int, float, bool or None
        Its arguments.
    work : float
        The call's cost, in the units of :data:`IN_PROCESS_WORK`.

    Raises
    ------
    KeyboardInterrupt
        On Ctrl-C; the child is killed first.
    DfidError
        What the function raised (the same class), or that the child process died.
    """
    from . import _core, threads

    if work <= IN_PROCESS_WORK or threading.current_thread() is not threading.main_thread():
        return threads.interruptible(getattr(_core, name), *args)
    result = _in_child(name, args, _core.__file__)
    if result is None:  # no child can run here: a frozen app, or no usable interpreter
        return threads.interruptible(getattr(_core, name), *args)
    return result


def _in_child(name: str, args: tuple, core: str) -> Any:
    import numpy as np

    from . import exceptions

    header: dict[str, Any] = {"path": list(sys.path), "core": core, "name": name, "args": []}
    arrays: dict[str, Any] = {}
    for i, a in enumerate(args):
        if isinstance(a, np.ndarray):
            arrays[f"a{i}"] = a
            header["args"].append({"array": f"a{i}"})
        else:
            header["args"].append({"value": a})
    if not (sys.executable and os.path.isfile(sys.executable) and os.path.isfile(__file__)):
        return None
    packed = io.BytesIO()  # its own buffer: a zip's offsets count from its own start
    np.savez(packed, **arrays)
    with tempfile.TemporaryFile() as payload:  # a pipe would need a writer thread
        payload.write(json.dumps(header).encode() + b"\n" + packed.getvalue())
        payload.seek(0)
        try:
            child = subprocess.Popen(
                [sys.executable, "-I", __file__],
                stdin=payload,
                stdout=subprocess.PIPE,
                stderr=subprocess.PIPE,
            )
        except OSError:
            return None
    try:
        out, err = _wait(child)
    finally:
        if child.poll() is None:  # Ctrl-C, or any error here: the work stops with us
            child.kill()
            child.wait()
    if child.returncode == _CANNOT_RUN:
        return None
    line, _, rest = out.partition(b"\n")
    try:
        reply = json.loads(line)
    except ValueError:
        reply = None
    if child.returncode != 0 or not isinstance(reply, dict):
        tail = err.decode(errors="replace").strip().splitlines()[-3:]
        how = (
            f"was killed by signal {-child.returncode}"
            if child.returncode < 0
            else f"exited with status {child.returncode}"
        )
        raise exceptions.DfidError(
            f"the process computing {name} {how}"
            + (f": {' / '.join(tail)}" if tail else "")
            + " (out of memory? DFID_THREADS=1 or a smaller problem may help)"
        )
    if "error" in reply:
        kind = reply["error"]
        cls = getattr(exceptions, kind) if kind in _ERRORS else exceptions.DfidError
        raise cls(reply["message"])
    with np.load(io.BytesIO(rest), allow_pickle=False) as got:
        values = [got[f"r{i}"] for i in range(reply["count"])]
    return tuple(values) if reply["tuple"] else values[0]


def _wait(child: subprocess.Popen) -> tuple[bytes, bytes]:
    """The child's output, waited for in short waits, where Ctrl-C arrives."""
    while True:
        try:
            return child.communicate(timeout=0.05)
        except subprocess.TimeoutExpired:
            pass


def _child() -> None:
    """The child's side: read the call, make it, write its arrays or its error. numpy is
    imported only once ``sys.path`` is the parent's."""
    import importlib.machinery
    import importlib.util

    stdin, stdout = sys.stdin.buffer, sys.stdout.buffer
    header = json.loads(stdin.readline())
    sys.path[:] = header["path"]
    try:
        import numpy

        loader = importlib.machinery.ExtensionFileLoader("dfid._core", header["core"])
        spec = importlib.util.spec_from_file_location("dfid._core", header["core"], loader=loader)
        assert spec is not None
        core = importlib.util.module_from_spec(spec)
        sys.modules["dfid._core"] = core  # the one a dfid import (an error's class) finds
        loader.exec_module(core)
    except Exception as exc:  # noqa: BLE001  (the parent computes it itself)
        print(f"cannot run here: {exc}", file=sys.stderr)
        sys.exit(_CANNOT_RUN)
    with numpy.load(io.BytesIO(stdin.read()), allow_pickle=False) as data:
        args = [data[a["array"]] if "array" in a else a["value"] for a in header["args"]]
    try:
        result = getattr(core, header["name"])(*args)
    except Exception as exc:  # noqa: BLE001  (its class and message go to the parent)
        reply: dict[str, Any] = {"error": type(exc).__name__, "message": str(exc)}
        stdout.write(json.dumps(reply).encode() + b"\n")
        return
    values = result if isinstance(result, tuple) else (result,)
    reply = {"count": len(values), "tuple": isinstance(result, tuple)}
    out = io.BytesIO()
    arrays: dict[str, Any] = {f"r{i}": numpy.asarray(v) for i, v in enumerate(values)}
    numpy.savez(out, **arrays)
    stdout.write(json.dumps(reply).encode() + b"\n" + out.getvalue())


if __name__ == "__main__":
    _child()
