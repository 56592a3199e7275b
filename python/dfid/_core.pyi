"""Type stubs of the Rust extension module ``dfid._core`` (see bindings/src/lib.rs)."""

from typing import final

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "Plant",
    "cheapest_cut",
    "era_realize",
    "fir_apply",
    "fxlms_inverse",
    "lms_identify",
    "lms_step_bound",
    "lstsq_fit",
    "lstsq_fit_correlated",
    "nearest_within",
    "pt_batch_pass",
    "pt_online_pass",
    "rainflow_count",
    "rainflow_damage",
    "rainflow_window_damage",
    "srs_peaks",
    "welch_power",
]

_F = NDArray[np.float64]

def fir_apply(taps: _F, x: _F, zi: _F | None = None) -> tuple[_F, _F]: ...
def lms_identify(
    x: _F,
    d: _F,
    taps: int,
    mu: float,
    normalized: bool,
    eps: float,
    leakage: float,
    passes: int,
    score_passes: bool,
    initial: _F | None = None,
) -> tuple[_F, _F, _F | None]: ...
def lms_step_bound(x: _F, taps: int) -> float: ...
def lstsq_fit(x: _F, d: _F, taps: int, ridge: float, workers: int = 1) -> _F: ...
def lstsq_fit_correlated(cxx: _F, cdx: _F, tail: _F, ridge: float, workers: int = 1) -> _F: ...
def era_realize(
    markov: _F, rows: int, cols: int, order: int | None = None, tol: float = 1e-8
) -> tuple[_F, _F, _F, _F, _F]: ...
def fxlms_inverse(
    taps: _F, reference: _F, length: int, delay: int, mu: float, passes: int
) -> tuple[_F, _F]: ...
def nearest_within(u: _F, lo: _F, hi: _F, steps: _F) -> _F: ...
def cheapest_cut(
    cost: _F, must: NDArray[np.bool_], min_gap: int, gap_cost: float
) -> NDArray[np.bool_]: ...
def rainflow_count(x: _F) -> tuple[_F, _F]: ...
def rainflow_damage(x: _F, exponent: float) -> float: ...
def rainflow_window_damage(x: _F, exponents: _F, window: int) -> _F: ...
def srs_peaks(x: _F, fs: float, freqs: _F, q: float) -> tuple[_F, _F, _F, _F]: ...
def welch_power(x: _F, window: _F, step: int, first: int, last: int) -> _F: ...
def pt_batch_pass(taps: _F, mu: _F, drive: _F, error: _F, wrap: bool) -> _F: ...
def pt_online_pass(
    plant: Plant, taps: _F, mu: _F, drive: _F, target: _F, wrap: bool
) -> tuple[_F, _F]: ...

@final
class Plant:
    @staticmethod
    def continuous(a: _F, b: _F, c: _F, d: _F, dt: float, substeps: int) -> Plant: ...
    @staticmethod
    def lure(
        a: _F,
        b: _F,
        c: _F,
        d: _F,
        dt: float,
        substeps: int,
        channels: list[tuple[str, list[float], list[float], list[float], list[float], list[float]]],
    ) -> Plant: ...
    @staticmethod
    def discrete(a: _F, b: _F, c: _F, d: _F) -> Plant: ...
    @property
    def n_inputs(self) -> int: ...
    @property
    def n_outputs(self) -> int: ...
    @property
    def n_states(self) -> int: ...
    @property
    def state(self) -> _F: ...
    @state.setter
    def state(self, x: _F) -> None: ...
    def reset(self) -> None: ...
    def step(self, u: _F) -> _F: ...
    def simulate(self, u: _F) -> _F: ...
