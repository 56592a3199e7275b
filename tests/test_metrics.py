from __future__ import annotations

import numpy as np
import pytest

from dfid import ShapeError, metrics


def test_nee_is_eq_2_51_per_channel():
    d = np.array([[1.0, 2.0], [-1.0, 0.0], [3.0, 2.0]])
    e = np.array([[0.1, 0.0], [0.0, 0.2], [0.0, 0.0]])
    np.testing.assert_allclose(metrics.nee(e, d), [0.01 / 11, 0.04 / 8])
    np.testing.assert_allclose(metrics.nee_db(e, d), 10 * np.log10([0.01 / 11, 0.04 / 8]))
    np.testing.assert_array_equal(metrics.max_abs_error(e), [0.1, 0.2])


def test_zero_target_and_shape_checks():
    assert metrics.nee([0.0, 0.0], [0.0, 0.0])[0] == 0.0
    assert metrics.nee([1.0, 0.0], [0.0, 0.0])[0] == np.inf
    assert metrics.nee_db([0.0], [1.0])[0] == -np.inf
    with pytest.raises(ShapeError):
        metrics.nee(np.zeros((3, 2)), np.ones((3, 1)))
    with pytest.raises(ShapeError):
        metrics.nee(np.zeros(3), np.ones(4))
