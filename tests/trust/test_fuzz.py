"""Property-based fuzz of the readers (hypothesis): whatever bytes a file holds, reading it
returns a time history or raises FileFormatError, quickly and without reserving more than
the file could hold."""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from dfid import io
from dfid.exceptions import FileFormatError

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

# asammdf and h5netcdf objects that failed to open complain in their destructors.
pytestmark = pytest.mark.filterwarnings("ignore::pytest.PytestUnraisableExceptionWarning")

EXTENSIONS = ("drv", "wav", "csv", "npz", "uff", "tdms", "mf4", "nc")


def _seed(ext: str) -> bytes:
    rng = np.random.default_rng(0)
    history = io.TimeHistory(rng.standard_normal((300, 2)), 500.0, ("a", "b"), ("m", "N"))
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / f"seed.{ext}"
        io.write(path, history)
        return path.read_bytes()


SEEDS = {ext: _seed(ext) for ext in EXTENSIONS}


@st.composite
def mutated(draw, ext: str) -> bytes:
    data = bytearray(SEEDS[ext])
    for _ in range(draw(st.integers(1, 6))):
        kind = draw(st.sampled_from(["flip", "cut", "splice", "number"]))
        if not data:
            break
        i = draw(st.integers(0, len(data) - 1))
        if kind == "flip":
            data[i] = draw(st.integers(0, 255))
        elif kind == "cut":
            data = data[:i]
        elif kind == "splice":
            j = draw(st.integers(i, len(data)))
            data[i:i] = data[i:j][:4096]
        else:
            value = draw(st.sampled_from([0, 2**31 - 1, 2**32 + 7, 10**12, 2**62]))
            data[i : i + 8] = value.to_bytes(8, "little")
    return bytes(data)


@contextlib.contextmanager
def as_file(data: bytes, ext: str) -> Iterator[str]:
    """``data`` as a temporary ``.ext`` file, removed afterwards; yields its path."""
    fd, name = tempfile.mkstemp(suffix=f".{ext}")
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        yield name
    finally:
        os.unlink(name)


@pytest.mark.parametrize("ext", EXTENSIONS)
def test_a_mutated_file_reads_or_raises_file_format_error(ext):
    @settings(
        max_examples=60,
        deadline=2000,
        derandomize=True,
        suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
    )
    @given(mutated(ext))
    def check(data: bytes) -> None:
        with as_file(data, ext) as name:
            try:
                history = io.read(name)
            except FileFormatError:
                return
            assert history.data.nbytes <= 64 * max(len(data), 1 << 20)

    check()
