"""The acoustic room's builders: its rig, the target recorded in it and its identification
by chirps (chapter 7). The one module of the campaign wing that imports :mod:`dfid.acoustic`."""

from __future__ import annotations

import numpy as np

from .. import acoustic
from ..daq import AcousticRoom
from ..daq.room import CONFIGURATIONS
from ..models import FirModel
from ..rig import Rig
from .inputs import AcousticRig, AcousticTarget, IdentifiedModel

__all__ = ["aligned", "model", "rig", "target"]


def rig(spec: AcousticRig) -> AcousticRoom:
    """The room of ``[rig] acoustic``, in its layout.

    Parameters
    ----------
    spec : AcousticRig
    """
    speakers, mics = CONFIGURATIONS[spec.acoustic]
    return AcousticRoom(spec.layout, speakers=speakers, mics=mics, seed=spec.seed)


def target(spec: AcousticRig, wanted: AcousticTarget) -> np.ndarray:
    """The target of ``[target] acoustic``, recorded as the thesis did: in the unshifted
    layout, from known speaker inputs.

    Parameters
    ----------
    spec : AcousticRig
    wanted : AcousticTarget

    Returns
    -------
    ndarray, shape (samples, microphones)
    """
    speakers, mics = CONFIGURATIONS[spec.acoustic]
    recording = AcousticRoom(speakers=speakers, mics=mics, seed=spec.seed)
    data, _ = acoustic.record_target(recording, wanted.acoustic)
    return data


def model(played: Rig, spec: IdentifiedModel, taps: int) -> tuple[FirModel, np.ndarray, np.ndarray]:
    """The room's paths identified by chirps (:func:`dfid.acoustic.identify_paths`, its
    own length unless ``[model] seconds`` is given).

    Parameters
    ----------
    played : Rig
    spec : IdentifiedModel
    taps : int

    Returns
    -------
    model : FirModel
    drive, response : ndarray
        The chirps played and what the microphones recorded.
    """
    if spec.seconds is None:  # the room's own length
        paths = acoustic.identify_paths(played, taps=taps, method=spec.identify)
    else:
        paths = acoustic.identify_paths(
            played, taps=taps, method=spec.identify, seconds=float(spec.seconds)
        )
    return paths.model, paths.drive, paths.response


def aligned(played: Rig, over: FirModel) -> Rig:
    """``played`` with each measurement aligned to ``over``'s prediction of its drive.

    Parameters
    ----------
    played : Rig
    over : FirModel
    """
    return acoustic.AlignedRig(played, over)
