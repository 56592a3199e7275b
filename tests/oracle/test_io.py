"""Time-history files: round trips within each format's quantisation, RPC III against the
independent rpc3-file package, and clear errors on malformed files."""

import numpy as np
import pytest

import dfid
from dfid import io
from dfid.io import TimeHistory


@pytest.fixture
def history():
    rng = np.random.default_rng(3)
    t = np.arange(5003) / 512.0
    data = np.column_stack([1200 * np.sin(2 * np.pi * 3 * t), rng.standard_normal(5003) * 0.02])
    return TimeHistory(data, 512.0, ["wheel force FL", "body accel"], ["N", "m/s^2"])


@pytest.mark.parametrize("ext", [".rsp", ".drv", ".tim"])
def test_rpc3_integer_round_trip_within_half_a_step(tmp_path, history, ext):
    path = tmp_path / f"run{ext}"
    io.write(path, history)
    back = io.read(path)
    step = np.abs(history.data).max(axis=0) / io.INT_FULL_SCALE
    assert back.data.shape == history.data.shape
    assert np.all(np.abs(back.data - history.data) <= 0.5 * step + 1e-15)
    assert back.fs == history.fs
    assert back.names == history.names and back.units == history.units
    assert back.header["TIME_TYPE"] == ("DRIVE" if ext == ".drv" else "RESPONSE")


def test_rpc3_float_round_trip_is_float32_exact(tmp_path, history):
    path = tmp_path / "f.rsp"
    io.write_rpc3(path, history, data_type="FLOATING_POINT", pts_per_frame=256, frames_per_group=4)
    back = io.read(path)
    assert np.array_equal(back.data, history.data.astype(np.float32).astype(np.float64))


def test_rpc3_matches_the_rpc3_file_package(tmp_path, history):
    rpc3 = pytest.importorskip("rpc3")
    ours = tmp_path / "ours.rsp"
    io.write_rpc3(ours, history)
    channels, params = rpc3.read(str(ours))
    assert [c.name for c in channels] == list(history.names)
    assert [c.unit for c in channels] == list(history.units)
    assert channels[0].dt == pytest.approx(1 / history.fs)
    theirs = np.column_stack([c.data for c in channels])
    assert theirs.shape == history.data.shape
    step = np.abs(history.data).max(axis=0) / io.INT_FULL_SCALE
    assert np.all(np.abs(theirs - history.data) <= 0.5 * step + 1e-6 * np.abs(history.data))
    # ... and we read what it writes.
    written = tmp_path / "theirs.rsp"
    rpc3.write(
        str(written),
        [
            rpc3.Channel(n, u, 1 / history.fs, history.data[:, i])
            for i, (n, u) in enumerate(zip(history.names, history.units, strict=True))
        ],
        pts_per_group=1024,
    )
    back = io.read(written)
    assert back.names == history.names and back.fs == pytest.approx(history.fs)
    assert np.all(np.abs(back.data - history.data) <= 0.5 * step + 1e-6 * np.abs(history.data))


def test_malformed_rpc3_files_raise_clear_errors(tmp_path, history):
    good = tmp_path / "good.rsp"
    io.write_rpc3(good, history)
    raw = good.read_bytes()

    def bad(name, payload, match):
        p = tmp_path / name
        p.write_bytes(payload)
        with pytest.raises(dfid.FileFormatError, match=match):
            io.read(p)

    bad("short.rsp", raw[:-100], "truncated")
    bad("tiny.rsp", raw[:200], "too short")
    bad("header.rsp", raw[:1000], "truncated inside")
    bad("junk.rsp", b"\x07" * 4096, "not an RPC III")
    wrong_channels = raw.replace(b"CHANNELS" + b"\0" * 24 + b"2", b"CHANNELS" + b"\0" * 24 + b"9")
    bad("channels.rsp", wrong_channels, "truncated")
    ascii_fmt = raw.replace(b"BINARY_IEEE_LITTLE_END", b"ASCII" + b"\0" * 17)
    bad("ascii.rsp", ascii_fmt, "not supported")


def test_wav_csv_npz_round_trips(tmp_path, history):
    io.write(tmp_path / "a.wav", history)
    wav = io.read(tmp_path / "a.wav")
    assert np.array_equal(wav.data, history.data.astype(np.float32))
    assert wav.fs == 512.0
    io.write(tmp_path / "a.csv", history)
    table = io.read(tmp_path / "a.csv")
    assert np.array_equal(table.data, history.data)  # 17 digits: exact
    assert table.names == history.names and table.units == history.units
    assert table.fs == pytest.approx(512.0, rel=1e-12)
    io.write(tmp_path / "a.npz", history)
    npz = io.read(tmp_path / "a.npz")
    assert np.array_equal(npz.data, history.data) and npz.names == history.names


def test_int16_wav_is_full_scale(tmp_path):
    h = TimeHistory(np.linspace(-1, 1, 101)[:, None], 12_000.0)
    io.write_wav(tmp_path / "s.wav", h, subtype="int16")
    assert np.allclose(io.read(tmp_path / "s.wav").data, h.data, atol=1 / 32767)
    with pytest.raises(dfid.ParameterError, match="full scale"):
        io.write_wav(
            tmp_path / "loud.wav", TimeHistory(np.full((10, 1), 2.0), 8000.0), subtype="int16"
        )


@pytest.mark.filterwarnings("ignore::scipy.io.wavfile.WavFileWarning")
def test_malformed_csv_wav_npz(tmp_path):
    (tmp_path / "ragged.csv").write_text("time [s],a [N]\n0,1\n0.1\n0.2,3\n")
    with pytest.raises(dfid.FileFormatError, match="line 3"):
        io.read(tmp_path / "ragged.csv")
    (tmp_path / "jump.csv").write_text("time [s],a [N]\n0,1\n0.1,2\n0.5,3\n")
    with pytest.raises(dfid.FileFormatError, match="uniformly"):
        io.read(tmp_path / "jump.csv")
    (tmp_path / "text.csv").write_text("time [s],a [N]\n0,1\n0.1,x\n0.2,3\n")
    with pytest.raises(dfid.FileFormatError, match="not a number"):
        io.read(tmp_path / "text.csv")
    (tmp_path / "noise.wav").write_bytes(b"RIFF1234WAVEjunk")
    with pytest.raises(dfid.FileFormatError, match="WAV"):
        io.read(tmp_path / "noise.wav")
    np.savez(tmp_path / "obj.npz", data=np.array([{"a": 1}], dtype=object), fs=1.0)
    with pytest.raises(dfid.FileFormatError):
        io.read(tmp_path / "obj.npz")  # would need pickle: refused
    with pytest.raises(dfid.ParameterError, match="format"):
        io.read(tmp_path / "obj.npz", format="mat")
    with pytest.raises(FileNotFoundError):
        io.read(tmp_path / "missing.rsp")


def test_writes_are_atomic(tmp_path, history, monkeypatch):
    path = tmp_path / "drive.drv"
    io.write(path, history)
    before = path.read_bytes()

    def crash(*_a, **_k):
        raise OSError("disk full")

    monkeypatch.setattr(io.os, "replace", crash)
    with pytest.raises(OSError, match="disk full"):
        io.write(path, TimeHistory(history.data * 2, history.fs))
    assert path.read_bytes() == before  # the old file is intact
    assert [p.name for p in tmp_path.iterdir()] == ["drive.drv"]  # no temporary left
