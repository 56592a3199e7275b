"""UFF 58, TDMS, MDF4 and netCDF: every format round-trips, reads what the well-kept
library of each writes, and writes what it reads (pyuff, npTDMS, asammdf, h5netcdf)."""

from __future__ import annotations

import numpy as np
import pytest

from dfid import FileFormatError, ParameterError, io
from dfid.exceptions import MissingDependencyError

FS = 512.0


@pytest.fixture
def history() -> io.TimeHistory:
    rng = np.random.default_rng(0)
    return io.TimeHistory(
        rng.standard_normal((1001, 3)), FS, ("a_FL", "F_R", "s"), ("m/s^2", "N", "m")
    )


@pytest.mark.parametrize("ext", ["uff", "tdms", "mf4", "nc"])
def test_every_format_round_trips(tmp_path, history, ext):
    path = tmp_path / f"x.{ext}"
    io.write(path, history)
    back = io.read(path)
    assert back.fs == FS and back.names == history.names and back.units == history.units
    tol = 1e-11 if ext == "uff" else 0.0  # UFF is ASCII with 13 significant digits
    np.testing.assert_allclose(back.data, history.data, rtol=tol, atol=tol)
    assert [p.name for p in tmp_path.iterdir()] == [path.name]  # no temporary left


def test_uff_is_what_pyuff_reads_and_writes(tmp_path, history):
    pyuff = pytest.importorskip("pyuff")
    ours = tmp_path / "ours.uff"
    io.write(ours, history)
    sets = pyuff.UFF(str(ours)).read_sets()
    assert [s["type"] for s in sets] == [58] * 3
    for c, s in enumerate(sets):
        np.testing.assert_allclose(s["data"], history.data[:, c], rtol=1e-11)
        assert s["id1"].strip() == history.names[c]
        assert s["x"][1] - s["x"][0] == pytest.approx(1 / FS, rel=1e-5)
        assert s["ordinate_axis_units_lab"].strip() == history.units[c]
    theirs = tmp_path / "theirs.uff"
    t = np.arange(500) / 1000.0
    made = [
        pyuff.prepare_58(
            binary=0,
            func_type=1,
            rsp_node=i + 1,
            rsp_dir=1,
            ref_node=0,
            ref_dir=0,
            data=np.sin(2 * np.pi * (i + 1) * t),
            x=t,
            id1=f"channel {i}",
            abscissa_spec_data_type=17,
            ordinate_spec_data_type=12,
            orddenom_spec_data_type=0,
            ordinate_axis_units_lab="g",
        )
        for i in range(2)
    ]
    pyuff.UFF(str(theirs)).write_sets(made, mode="overwrite")
    got = io.read(theirs)
    assert got.fs == pytest.approx(1000.0, rel=1e-6) and got.names == ("channel 0", "channel 1")
    assert got.units == ("g", "g")
    np.testing.assert_allclose(got.data[:, 1], np.sin(2 * np.pi * 2 * t), atol=1e-11)


def test_tdms_is_what_nptdms_reads_and_writes(tmp_path, history):
    nptdms = pytest.importorskip("nptdms")
    ours = tmp_path / "ours.tdms"
    io.write(ours, history)
    f = nptdms.TdmsFile.read(ours)
    channel = f["dfid"]["F_R"]
    np.testing.assert_array_equal(channel[:], history.data[:, 1])
    assert channel.properties["wf_increment"] == 1 / FS
    assert channel.properties["unit_string"] == "N"
    theirs = tmp_path / "theirs.tdms"
    with nptdms.TdmsWriter(theirs) as w:
        w.write_segment(
            [
                nptdms.RootObject({"title": "logger"}),
                nptdms.GroupObject("Measured"),
                *(
                    nptdms.ChannelObject(
                        "Measured", name, np.arange(100.0) * (i + 1), {"wf_increment": 0.002}
                    )
                    for i, name in enumerate(("left", "right"))
                ),
            ]
        )
    got = io.read(theirs)
    assert got.fs == 500.0 and got.names == ("left", "right")
    np.testing.assert_array_equal(got.data[:, 1], np.arange(100.0) * 2)


def test_mdf_is_what_asammdf_reads_and_writes(tmp_path, history):
    asammdf = pytest.importorskip("asammdf")
    ours = tmp_path / "ours.mf4"
    io.write(ours, history)
    with asammdf.MDF(str(ours)) as mdf:
        sig = mdf.get("s")
        np.testing.assert_array_equal(sig.samples, history.data[:, 2])
        assert sig.unit == "m"
        np.testing.assert_allclose(np.diff(sig.timestamps), 1 / FS)
    theirs = tmp_path / "theirs.mf4"
    t = np.arange(2000) / 1000.0
    mdf = asammdf.MDF(version="4.10")
    mdf.append(
        [
            asammdf.Signal(np.cos(t), t, name="wheel_FL", unit="m"),
            asammdf.Signal(np.sin(t), t, name="wheel_FR", unit="m"),
        ]
    )
    mdf.save(theirs, overwrite=True)
    mdf.close()
    got = io.read(theirs)
    assert got.fs == pytest.approx(1000.0) and got.names == ("wheel_FL", "wheel_FR")
    np.testing.assert_array_equal(got.data[:, 0], np.cos(t))


def test_a_rich_mdf_file_of_asammdf_reads_through_the_link_check(tmp_path):
    """Several groups, conversions, comments, attachments and a file history: the link walk
    that refuses loops refuses none of these."""
    asammdf = pytest.importorskip("asammdf")
    t = np.arange(500) / 100.0
    mdf = asammdf.MDF(version="4.10")
    for k in range(3):
        mdf.append(
            [
                asammdf.Signal(
                    np.arange(500) * (k + 1),
                    t,
                    name=f"raw{k}",
                    unit="count",
                    comment=f"channel {k}",
                    conversion={"a": 0.5, "b": 1.0},
                ),
                asammdf.Signal(np.sin(t + k), t, name=f"wave{k}", unit="m"),
            ],
            comment=f"group {k}",
        )
    mdf.attach(b"calibration sheet", file_name="cal.txt", comment="calibration")
    path = tmp_path / "rich.mf4"
    mdf.save(path, overwrite=True)
    mdf.close()
    got = io.read(path)
    assert got.names == ("raw0", "wave0") and got.fs == pytest.approx(100.0)
    np.testing.assert_allclose(got.data[:, 0], 0.5 * np.arange(500) + 1.0)


@pytest.mark.parametrize("offset,told", [(24, "loop"), (32, "")])
def test_an_mdf_block_linking_to_itself_is_refused_at_once(tmp_path, history, offset, told):
    """The repro of the issue: a file-history block whose next link (offset 24) is itself
    made asammdf read forever, its memory growing about 10 MB/s. A comment link to itself
    (offset 32) is no list: asammdf reads it as a comment and the data as they are."""
    import subprocess
    import sys

    pytest.importorskip("asammdf")
    path = tmp_path / "loop.mf4"
    io.write(path, history)
    raw = bytearray(path.read_bytes())
    block = raw.find(b"##FH")
    raw[block + offset : block + offset + 8] = block.to_bytes(8, "little")
    path.write_bytes(bytes(raw))
    code = (
        f"import dfid\ntry:\n    print(dfid.io.read({str(path)!r}).data.shape)\n"
        "except dfid.FileFormatError as e:\n    print(e)"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=60, check=True
    ).stdout
    assert told in out and ("loop" in out or "(1001, 3)" in out)


def test_netcdf_reads_rattlesnakes_stream_layout_and_writes_it(tmp_path, history):
    legacy = pytest.importorskip("h5netcdf.legacyapi")
    theirs = tmp_path / "stream.nc"
    data = np.random.default_rng(1).standard_normal((2, 3000))
    # As Rattlesnake streams: an unlimited time dimension, time_data by channel, and the
    # channel table as string variables in /channels.
    with legacy.Dataset(theirs, "w") as f:
        f.createDimension("response_channels", 2)
        f.createDimension("time_samples", None)
        f.sample_rate = 2048.0
        var = f.createVariable("time_data", "f8", ("response_channels", "time_samples"))
        var[:, :3000] = data
        for label, values in (
            ("node_number", ["101", "102"]),
            ("node_direction", ["X+", "Z-"]),
            ("unit", ["g", "g"]),
        ):
            v = f.createVariable("/channels/" + label, str, ("response_channels",))
            for i, value in enumerate(values):
                v[i] = value
    got = io.read(theirs)
    assert got.fs == 2048.0 and got.names == ("101X+", "102Z-") and got.units == ("g", "g")
    np.testing.assert_array_equal(got.data, data.T)
    ours = tmp_path / "ours.nc"
    io.write(ours, history)
    with legacy.Dataset(ours, "r") as f:
        assert float(f.sample_rate) == FS
        np.testing.assert_array_equal(f.variables["time_data"][...], history.data.T)
        assert list(f["channels"].variables["unit"][...]) == list(history.units)


def test_malformed_files_raise_file_format_error(tmp_path):
    for ext, text in (
        ("uff", "    -1\n    58\nname\n"),  # no closing -1
        ("uff", "    -1\n   151\nheader only\n    -1\n"),  # no dataset 58
        ("tdms", "not a tdms file at all"),
        ("mf4", "not an mdf file"),
        ("nc", "not netcdf"),
    ):
        path = tmp_path / f"bad.{ext}"
        path.write_text(text)
        with pytest.raises(FileFormatError):
            io.read(path)


def test_a_missing_library_names_the_extra(tmp_path, history, monkeypatch):
    import importlib

    real = importlib.import_module

    def without(name, *args):
        if name == "nptdms":
            raise ImportError(name)
        return real(name, *args)

    monkeypatch.setattr(importlib, "import_module", without)
    with pytest.raises(MissingDependencyError, match=r"pip install 'dfid\[formats\]'"):
        io.write(tmp_path / "x.tdms", history)


@pytest.mark.parametrize(
    "names,units,what",
    [
        (("Zugkraft Ω", "b", "c"), ("N", "N", "N"), "name"),
        (("a", "b", "c"), ("N", "m/s²", "m"), "unit"),
        (("a" * 81, "b", "c"), ("N", "N", "N"), "name"),
        (("a", "b\nc", "d"), ("N", "N", "N"), "name"),
        (("a", "b", "c"), ("N", "kilonewton metres per s", "m"), "unit"),
    ],
)
def test_uff_refuses_a_name_or_unit_it_would_alter(tmp_path, names, units, what):
    """UFF fields are fixed-width ASCII: a name it cannot hold is refused, not turned into
    '?' or cut short, and nothing is written."""
    h = io.TimeHistory(np.zeros((10, 3)), FS, names, units)
    with pytest.raises(ParameterError, match=f"channel {what}"):
        io.write(tmp_path / "x.uff", h)
    assert list(tmp_path.iterdir()) == []
