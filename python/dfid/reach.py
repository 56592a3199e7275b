"""Whether a target is within a rig's reach: the drive the model says it needs, against the
drive limits, before the rig first moves.

A target beyond reach (a road measured on another car, a file scaled wrongly, a level the
actuators cannot give) iterates to a poor error at best and, clipped run after run, leaves a
drive that replicates nothing. :func:`check` says so before run 1, from the model alone.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from ._arrays import as_signal, positive_float, warn_user
from ._lazy import lazy
from .convolution import BlockFir
from .exceptions import ParameterError
from .inverse import weighted_inverse
from .limits import DriveLimits
from .models import FirModel
from .scaling import output_weights

if TYPE_CHECKING:
    import scipy.fft
else:
    scipy = lazy("scipy")

__all__ = ["MARGIN", "RATE_MARGIN", "RIDGE", "Reach", "ReachWarning", "check", "needed_drive"]

#: The Tikhonov ridge of :func:`needed_drive` (λ² relative to the largest singular value's
#: square): lines the model transmits 60 dB below its strongest are damped, so that the
#: needed drive is not the inverse of noise.
RIDGE = 1e-6

#: How far (a ratio) the needed drive's extremes or RMS may go over a limit before the
#: target is flagged: the estimate is a model's (within 25 % of the exact drive's extremes
#: on the benches' lap targets), so a target needing a little more is let through.
MARGIN = 1.5

#: The same for the rate: a difference of the estimate, which its error at high frequency
#: inflates (up to 2x the exact drive's on the benches' lap targets).
RATE_MARGIN = 3.0


class ReachWarning(UserWarning):
    """The model says the target needs a drive beyond the limits."""


def needed_drive(model: FirModel, target: object, *, ridge: float = RIDGE) -> np.ndarray:
    """The drive the model says reproduces ``target``: its regularized inverse applied to
    the target (what a frequency-domain controller's first drive is).

    The inverse is designed on ``16 n_taps`` lines (at least 4,096), each output weighted by
    the inverse RMS of its target and each input scaled to unit RMS gain, damped
    (Tikhonov, :func:`dfid.inverse.line_inverse`) by ``ridge``, and applied by overlap-save
    blocks (non-causal, centred): the cost is linear in the record and its memory that of
    the signals.

    Parameters
    ----------
    model : FirModel
    target : array_like, shape (samples, n_outputs)
    ridge : float
        Tikhonov λ² relative to the largest singular value's square, in (0, 1).

    Returns
    -------
    ndarray, shape (samples, n_inputs)
    """

    if not isinstance(model, FirModel):
        raise ParameterError(f"model must be a dfid.FirModel, got {type(model).__name__}")
    d = as_signal(target, "target", model.n_outputs)
    if not (isinstance(ridge, (int, float)) and 0 < ridge < 1):
        raise ParameterError(f"ridge must be in (0, 1), got {ridge!r}")
    n = max(4096, 1 << int(np.ceil(np.log2(16 * model.n_taps))))
    # The model's response on the n-point DFT's lines (n ≥ n_taps: exact).
    H = scipy.fft.rfft(model.taps, n=n, axis=2).transpose(2, 0, 1)
    w = output_weights(d, "target")
    pinv = weighted_inverse(H, w, rule="tikhonov", ridge=ridge).pinv  # (F, M, N)
    # The inverse's impulse response, centred: half its lines' period of look-ahead.
    kernel = np.roll(scipy.fft.irfft(pinv, n=n, axis=0), n // 2, axis=0)
    return BlockFir(kernel, n // 2, d.shape[0])(d)


@dataclass(frozen=True)
class Reach:
    """The drive a target needs against the limits (:func:`check`).

    Attributes
    ----------
    ratios : dict of str to ndarray, shape (n_inputs,)
        Per limit given (``"min"``, ``"max"``, ``"max_rate"``, ``"max_rms"``), the needed
        drive's extreme (or rate, or RMS) over the limit, per input: over 1 goes beyond it.
    findings : list of str
        One line per input and limit the needed drive goes over by more than its margin.
    """

    ratios: dict[str, np.ndarray]
    findings: list[str] = field(default_factory=list)

    @property
    def reachable(self) -> bool:
        """No input needs more than the margin over any limit."""
        return not self.findings

    @property
    def message(self) -> str:
        """The findings in one warning ("" when reachable)."""
        if not self.findings:
            return ""
        more = len(self.findings) - 4
        return (
            "the model says the target is beyond the drive limits: "
            + "; ".join(self.findings[:4])
            + (f"; and {more} more" if more > 0 else "")
            + ". The runs will be clipped and fall short of it: check the target's level, "
            "units and channels, or the limits"
        )

    @property
    def worst(self) -> float:
        """The largest ratio over every limit and input (0 with no limits)."""
        return max((float(np.max(r)) for r in self.ratios.values()), default=0.0)


def check(
    model: FirModel,
    target: object,
    limits: DriveLimits | None,
    *,
    names: tuple[str, ...] | None = None,
    margin: float = MARGIN,
    rate_margin: float = RATE_MARGIN,
    warn: bool = True,
) -> Reach:
    """Whether ``target`` is within reach: :func:`needed_drive` against ``limits``.

    Parameters
    ----------
    model : FirModel
    target : array_like, shape (samples, n_outputs)
    limits : DriveLimits or None
        None: nothing to go beyond.
    names : tuple of str, optional
        The inputs' names, for the findings.
    margin : float
        The ratio over an amplitude or RMS limit that is flagged (≥ 1).
    rate_margin : float
        The ratio over a rate limit that is flagged (≥ 1).
    warn : bool
        Issue a :class:`ReachWarning` when something is flagged.

    Returns
    -------
    Reach
    """
    for name, value in (("margin", margin), ("rate_margin", rate_margin)):
        if positive_float(value, name) < 1:
            raise ParameterError(f"{name} must be at least 1, got {value}")
    if limits is None:
        return Reach({})
    u = needed_drive(model, target)
    c = u.shape[1]
    limits.check_channels(c)
    names = names or tuple(f"input {i}" for i in range(c))
    needed = {
        "min": (u.min(axis=0), "peak"),
        "max": (u.max(axis=0), "peak"),
        "max_rate": (np.abs(np.diff(u, axis=0)).max(axis=0) * model.fs, "rate"),
        "max_rms": (np.sqrt(np.mean(u**2, axis=0)), "RMS"),
    }
    lo, hi = limits._limit("min", c), limits._limit("max", c)
    # Excursions are measured from the middle of the window [min, max] (from 0 where one
    # side is open), so that a drive about an offset (a preload) is judged by its swing.
    middle = (
        (np.asarray(lo, float) + np.asarray(hi, float)) / 2
        if lo is not None and hi is not None
        else np.zeros(c)
    )
    ratios: dict[str, np.ndarray] = {}
    findings: list[str] = []
    for key, (value, what) in needed.items():
        bound = limits._limit(key, c)
        if bound is None:
            continue
        bound = np.broadcast_to(np.asarray(bound, float), (c,))
        centre = middle if key in ("min", "max") else np.zeros(c)
        reach, room = value - centre, bound - centre
        if key == "min":
            reach, room = -reach, -room
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.where(room > 0, reach / room, np.where(reach > room, np.inf, 0.0))
        ratio = np.maximum(ratio, 0.0)
        ratios[key] = ratio
        for i in np.flatnonzero(ratio > (rate_margin if key == "max_rate" else margin)):
            findings.append(
                f"{names[i]} needs a {what} of {value[i]:.4g} against its {key} of "
                f"{bound[i]:.4g} ({ratio[i]:.3g}x)"
            )
    reach = Reach(ratios, findings)
    if warn and findings:
        warn_user(reach.message, ReachWarning)
    return reach
