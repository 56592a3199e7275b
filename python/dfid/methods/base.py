"""The protocol every DFID method follows, and the step rules they share."""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

from .._arrays import positive_float, unit_interval
from ..exceptions import ParameterError
from ..models import FirModel
from ..operator import ModelOperator

__all__ = ["Method", "given_step", "gradient_step"]


@runtime_checkable
class Method(Protocol):
    """An update law for the replication loop.

    ``start`` is called once with the target and the samples being adapted before the first
    update; ``update`` gets the drive that was played, its measured response and the error
    the method may use (zero outside the adapted samples) and returns the next drive (the
    loop restores the drive outside the adapted samples); ``relax`` scales the
    method's step after a rejected run; ``history`` lists one dict of diagnostics per update.
    A method may also define ``rejected(drive, response)``: the loop passes it each rejected
    run's drive and response, before ``relax``, to learn from; ``retarget(target)``,
    which a level ramp calls when the target steps up (a method that keeps only the errors it
    is given needs none); and ``bound(limits)``, called before ``start`` with the
    :class:`~dfid.DriveLimits` (or None) the loop will play its drives within, to plan them
    inside.
    """

    name: str
    history: list[dict]

    def start(self, target: np.ndarray, fs: float, mask: np.ndarray) -> None:
        """Prepare for a target.

        Parameters
        ----------
        target : ndarray, shape (samples, n_outputs)
        fs : float
            Hz.
        mask : ndarray of bool, shape (samples,)
            The samples being adapted.
        """
        ...

    def update(self, drive: np.ndarray, response: np.ndarray, error: np.ndarray) -> np.ndarray:
        """The next drive.

        Parameters
        ----------
        drive : ndarray, shape (samples, n_inputs)
            What was played.
        response : ndarray, shape (samples, n_outputs)
            What was measured.
        error : ndarray, shape (samples, n_outputs)
            Target minus response, zero outside the adapted samples.

        Returns
        -------
        ndarray, shape (samples, n_inputs)
        """
        ...

    def relax(self, factor: float) -> None:
        """Shrink the step after a rejected run.

        Parameters
        ----------
        factor : float
            In (0, 1).
        """
        ...


def started(method: object) -> tuple[ModelOperator, np.ndarray]:
    """A gradient method's operator and step (its ``op`` and ``mu``), once its ``start``
    has made them.

    Parameters
    ----------
    method : PTFxLMS or EBPTFxLMS
    """
    op, mu = getattr(method, "op", None), getattr(method, "mu", None)
    if op is None or mu is None:
        raise ParameterError("call start(target, fs) first")
    return op, mu


def checked_model(model: object) -> FirModel:
    """``model`` if it is a :class:`~dfid.FirModel` with a path that is not all zeros.

    Parameters
    ----------
    model : object

    Raises
    ------
    ParameterError
        Not a FirModel, or every tap is zero (nothing to invert: identified from a silent
        record, or on a rig that returned nothing).
    """
    if not isinstance(model, FirModel):
        raise ParameterError("model must be a dfid.FirModel")
    if not np.any(model.taps):
        raise ParameterError(
            "the model is zero on every path, so it cannot be inverted: was it identified "
            "from a silent drive, or on a rig that recorded nothing?"
        )
    return model


def given_step(mu: object) -> np.ndarray:
    """A step given by the user, as an array: positive and finite numbers, or
    :class:`~dfid.exceptions.ParameterError`.

    Parameters
    ----------
    mu : float or array_like
    """
    try:
        arr = np.asarray(mu, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(f"mu must be a number or an array of numbers, got {mu!r}") from None
    if arr.size == 0 or not np.isfinite(arr).all() or (arr <= 0).any():
        raise ParameterError(f"mu must be positive and finite, got {mu}")
    return arr


def gradient_step(
    op: ModelOperator, mu: float | np.ndarray | None, safety: float, rule: str, fos: float
) -> np.ndarray:
    """The ``(N, M)`` step of a gradient pass ``u += μ Ĝᵀ e``.

    ``rule="svd"`` (the default of every method): ``μ = safety · 2 / λmax(ĜᵀĜ)``, the same
    step on every path, stable for ``safety < 1`` whatever the conditioning. ``rule="eq6.1"``:
    the thesis's per-path ``μ_nm = 2 / (K r_nm fos)`` with ``K r_nm = ‖ĝ_nm‖²`` the energy of
    the pulse train filtered by path (n, m). It is fragile: on the SISO benches fos = 50 gives
    steps about 3x too large; on an ill-conditioned MIMO plant the paths get wildly different
    steps and the update is no longer a gradient of any cost.

    Parameters
    ----------
    op : ModelOperator
    mu : float or array_like, shape (N, M), optional
        A given step, returned as an ``(N, M)`` array.
    safety : float
        Fraction of the stability limit (rule "svd").
    rule : {"svd", "eq6.1"}
    fos : float
        Factor of safety (rule "eq6.1").

    Returns
    -------
    ndarray, shape (N, M)
    """
    n, m = op.n_outputs, op.n_inputs
    if mu is not None:
        arr = given_step(mu)
        try:
            return np.broadcast_to(arr, (n, m)).copy()
        except ValueError:
            raise ParameterError(
                f"mu has shape {arr.shape}; it must be one step or one per (output, input), "
                f"({n}, {m})"
            ) from None
    safety = unit_interval(safety, "safety")
    if rule == "svd":
        return np.full((n, m), safety * 2.0 / op.lambda_max())
    if rule == "eq6.1":
        fos = positive_float(fos, "fos")
        energy = np.einsum("nmq,nmq->nm", op.model.taps, op.model.taps)
        with np.errstate(divide="ignore"):
            return np.where(energy > 0, 2.0 / (energy * fos), 0.0)
    raise ParameterError(f"step rule must be 'svd' or 'eq6.1', got {rule!r}")
