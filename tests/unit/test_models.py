"""A FIR model's NPZ file: one format, written and read in one place."""

from __future__ import annotations

import numpy as np
import pytest

import dfid
from dfid import FileFormatError, FirModel, ShapeError


def test_a_model_round_trips_through_its_npz_file_with_its_histories(tmp_path):
    rng = np.random.default_rng(0)
    model = FirModel(
        rng.standard_normal((2, 3, 40)),
        512.0,
        nee_history=rng.uniform(size=(5, 2)),
        prior_nee_history=rng.uniform(size=(5, 2)),
    )
    path = tmp_path / "m.npz"
    path.write_bytes(model.npz())
    back = FirModel.read_npz(path)
    np.testing.assert_array_equal(back.taps, model.taps)
    assert back.fs == 512.0
    np.testing.assert_array_equal(back.nee_history, model.nee_history)
    np.testing.assert_array_equal(back.prior_nee_history, model.prior_nee_history)
    path.write_bytes(model.npz(histories=False))
    bare = FirModel.read_npz(path)
    assert bare.nee_history is None and bare.prior_nee_history is None
    with np.load(path, allow_pickle=False) as z:
        assert sorted(z.files) == ["fs", "taps"]


def test_a_file_that_is_no_model_is_refused(tmp_path):
    path = tmp_path / "m.npz"
    np.savez(path, taps=np.ones((3, 4)), fs=100.0)  # 2-D taps
    with pytest.raises(ShapeError):
        FirModel.read_npz(path)
    np.savez(path, weights=np.ones((1, 1, 4)), fs=100.0)
    with pytest.raises(FileFormatError, match="taps"):
        FirModel.read_npz(path)
    path.write_bytes(b"not a zip at all")
    with pytest.raises(FileFormatError):
        FirModel.read_npz(path)
    np.savez(path, taps=np.ones((1, 1, 4)), fs=-1.0)
    with pytest.raises(dfid.ParameterError):
        FirModel.read_npz(path)
