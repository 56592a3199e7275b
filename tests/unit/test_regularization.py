"""Regularized, band-limited line inverses: each scheme against its matrix formula, GCV's
choice against the criterion evaluated literally, and the ill-conditioned quarter car."""

from __future__ import annotations

import numpy as np
import pytest

import dfid
from dfid import ParameterError, benches, ident, inverse


def random_lines(seed: int = 0, f: int = 40, n: int = 3, m: int = 2) -> np.ndarray:
    rng = np.random.default_rng(seed)
    h = rng.standard_normal((f, n, m)) + 1j * rng.standard_normal((f, n, m))
    h[:, :, 1] *= np.logspace(0, -5, f)[:, None]  # one direction fades: ill-conditioned
    return h


def test_truncation_is_numpys_pinv_line_by_line():
    h = random_lines()
    got = inverse.line_inverse(h, rule="truncate", rcond=1e-3)
    for f in range(h.shape[0]):
        np.testing.assert_allclose(got.pinv[f], np.linalg.pinv(h[f], rcond=1e-3), atol=1e-9)
    assert got.ridge is None


def test_tikhonov_is_the_damped_normal_equations():
    h = random_lines(1)
    got = inverse.line_inverse(h, rule="tikhonov", ridge=1e-4)
    scale = np.linalg.svd(h, compute_uv=False)[:, 0].max()
    lam2 = 1e-4 * scale**2
    assert got.ridge == 1e-4
    for f in range(h.shape[0]):
        hh = h[f].conj().T
        want = np.linalg.solve(hh @ h[f] + lam2 * np.eye(2), hh)
        np.testing.assert_allclose(got.pinv[f], want, rtol=1e-8, atol=1e-12)


def test_gcv_minimises_the_criterion_evaluated_literally():
    h = random_lines(2)
    rng = np.random.default_rng(3)
    x = rng.standard_normal((h.shape[0], 2)) + 1j * rng.standard_normal((h.shape[0], 2))
    rhs = np.einsum("fnm,fm->fn", h, x) + 0.05 * rng.standard_normal((h.shape[0], 3))
    got = inverse.line_inverse(h, rule="gcv", rhs=rhs)
    scale = np.linalg.svd(h, compute_uv=False)[:, 0].max()

    def gcv(ridge: float) -> float:
        lam2 = ridge * scale**2
        res, tr = 0.0, 0.0
        for f in range(h.shape[0]):
            hh = h[f].conj().T
            influence = h[f] @ np.linalg.solve(hh @ h[f] + lam2 * np.eye(2), hh)
            res += np.linalg.norm((np.eye(3) - influence) @ rhs[f]) ** 2
            tr += np.trace(np.eye(3) - influence).real
        return res / tr**2

    grid = np.logspace(-16, 0, 81)  # the ridges searched
    want = grid[int(np.argmin([gcv(r) for r in grid]))]
    np.testing.assert_allclose(got.ridge, want, rtol=1e-12)
    assert 1e-16 < got.ridge < 1  # noise in the rhs: some damping, not all


def test_lines_outside_the_band_get_no_drive():
    rig = benches.linear()
    x = benches.spring_identification_drive()
    model = ident.lstsq(x, rig.run(x), 400, fs=rig.fs)
    target = benches.service_target(rig)[:6000]
    drive = inverse.initial_drive(model, target, rig.fs, band=(2.0, 40.0))
    spectrum = np.abs(np.fft.rfft(drive[:, 0]))
    freqs = np.fft.rfftfreq(drive.shape[0], 1 / rig.fs)
    outside = (freqs < 2.0) | (freqs > 40.0)
    assert spectrum[outside].max() < 1e-9 * spectrum.max()
    with pytest.raises(ParameterError, match="band"):
        inverse.initial_drive(model, target, rig.fs, band=(40.0, 2.0))
    with pytest.raises(ParameterError, match="rule must be one of"):
        dfid.FreqILC(model, rule="ridge")
    with pytest.raises(ParameterError, match="needs ridge"):
        dfid.FreqILC(model, rule="tikhonov")


@pytest.mark.slow
def test_gcv_regularizes_the_ill_conditioned_quarter_car():
    # A 3000-tap model of the quarter car (3 outputs, a force and a road): some lines are
    # nearly singular, and the truncated inverse's first drive misses by far.
    spec = benches.BENCHES["quarter_car"]
    rig = spec.make()
    x = spec.drive(rig, 60.0, 7)
    with pytest.warns(ident.NoiseFitWarning):  # leakage fitted above the drive's band
        model = ident.lstsq(x, rig.run(x), 3000, fs=rig.fs)
    target = rig.run(spec.drive(rig, 20.0, 3))
    first = {
        reg: float(np.max(dfid.metrics.nee_db(target - rig.run(drive), target)))
        for reg in ("truncate", "gcv")
        for drive in [inverse.initial_drive(model, target, rig.fs, rule=reg)]
    }
    assert first["truncate"] > -10 and first["gcv"] < -15
    runs = {
        reg: dfid.replicate(rig, target, dfid.FreqILC(model, rule=reg), 6)
        for reg in ("truncate", "gcv")
    }
    # ILC corrects what the first drive missed; the regularized one stays ahead.
    assert runs["gcv"].nee_db[-1].max() < runs["truncate"].nee_db[-1].max() - 0.5
