"""Where a room's speakers and microphones stand (thesis fig 7.6), and the image sources of
its walls' reflections."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .._arrays import as_float_array, positive_float
from ..exceptions import ParameterError, ShapeError

__all__ = ["LAYOUTS", "Layout", "image_sources", "resolve"]


@dataclass(frozen=True)
class Layout:
    """Where the speakers and microphones stand, in metres, in a shoebox chamber.

    Parameters
    ----------
    speakers : array_like, shape (S, 3)
        Acoustic centres of the speakers.
    mics : array_like, shape (M, 3)
        Microphone diaphragms.
    mic_axes : array_like, shape (M, 3)
        The direction each microphone points (its axis of highest sensitivity); normalised.
    chamber : (float, float, float)
        Inside dimensions of the chamber (m), for the image sources of the reflections;
        every transducer must be inside.
    """

    speakers: np.ndarray
    mics: np.ndarray
    mic_axes: np.ndarray
    chamber: tuple[float, float, float] = (3.0, 2.5, 2.4)
    _checked: bool = field(default=False, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        s = as_float_array(self.speakers, "speakers", 2)
        m = as_float_array(self.mics, "mics", 2)
        a = as_float_array(self.mic_axes, "mic_axes", 2)
        for name, arr in (("speakers", s), ("mics", m), ("mic_axes", a)):
            if arr.shape[1] != 3:
                raise ShapeError(f"{name} must have shape (n, 3), got {arr.shape}")
        if a.shape != m.shape:
            raise ShapeError(f"mic_axes has shape {a.shape} but mics has {m.shape}")
        norms = np.linalg.norm(a, axis=1)
        if np.any(norms == 0):
            raise ParameterError("a microphone axis is the zero vector")
        box = np.array([positive_float(x, "chamber") for x in self.chamber])
        if box.shape != (3,):
            raise ShapeError("chamber must be three dimensions (m)")
        for name, arr in (("speaker", s), ("microphone", m)):
            outside = np.any((arr <= 0) | (arr >= box), axis=1)
            if outside.any():
                i = int(np.argmax(outside))
                raise ParameterError(f"{name} {i} at {arr[i]} m is outside the {box} m chamber")
        for i in range(m.shape[0]):
            if np.any(np.linalg.norm(s - m[i], axis=1) < 0.05):
                raise ParameterError(f"microphone {i} is within 5 cm of a speaker")
        object.__setattr__(self, "speakers", s)
        object.__setattr__(self, "mics", m)
        object.__setattr__(self, "mic_axes", a / norms[:, None])
        object.__setattr__(self, "chamber", tuple(float(x) for x in box))

    def distances(self) -> np.ndarray:
        """Direct-path distances (m), shape ``(M, S)``."""
        return np.linalg.norm(self.mics[:, None, :] - self.speakers[None, :, :], axis=2)


# Fig 7.6 of the thesis: two speakers on one wall facing two free-field microphones; after the
# targets were recorded the microphones moved, mic 1 nearer speaker 1 and turned toward it,
# mic 2 farther from speaker 2. Our copy of the figure has no legible dimensions, so these
# positions keep its geometry and the direction of each move, not its centimetres.
LAYOUTS = {
    "unshifted": Layout(
        speakers=np.array([[0.5, 0.85, 1.0], [0.5, 1.65, 1.0]]),
        mics=np.array([[1.6, 0.95, 1.05], [1.6, 1.55, 1.05]]),
        mic_axes=np.array([[-1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]]),
    ),
    "shifted": Layout(
        speakers=np.array([[0.5, 0.85, 1.0], [0.5, 1.65, 1.0]]),
        mics=np.array([[1.25, 1.05, 1.05], [2.05, 1.85, 1.1]]),
        mic_axes=np.array([[-1.0, -0.27, -0.07], [-1.0, -0.13, -0.06]]),
    ),
}


def resolve(layout: str | Layout) -> tuple[str, Layout]:
    """A preset's name and layout, or ``"custom"`` and the one given.

    Parameters
    ----------
    layout : str or Layout
        A key of :data:`LAYOUTS`, or a layout of one's own.

    Returns
    -------
    (str, Layout)
    """
    if isinstance(layout, str):
        if layout not in LAYOUTS:
            raise ParameterError(f"layout must be one of {sorted(LAYOUTS)} or a Layout")
        return layout, LAYOUTS[layout]
    if isinstance(layout, Layout):
        return "custom", layout
    raise ParameterError("layout must be a preset name or a dfid.daq.Layout")


def image_sources(
    layout: Layout, reflection: float, order: int
) -> list[tuple[np.ndarray, np.ndarray]]:
    """The shoebox chamber's image sources of each speaker (Allen and Berkley's method).

    Parameters
    ----------
    layout : Layout
    reflection : float
        Pressure reflection coefficient of every wall; an image of ``k`` bounces has
        amplitude ``reflection**k``.
    order : int
        The most bounces an image has.

    Returns
    -------
    list of (ndarray, ndarray)
        Per speaker: image positions ``(n, 3)`` (m) and amplitudes ``(n,)``, the direct path
        first.
    """
    box = np.array(layout.chamber)
    out = []
    for src in layout.speakers:
        pos, amp = [src], [1.0]
        if reflection > 0 and order > 0:
            rng = range(-order, order + 1)
            for nx in rng:
                for ny in rng:
                    for nz in rng:
                        for px in (0, 1):
                            for py in (0, 1):
                                for pz in (0, 1):
                                    n, p = np.array([nx, ny, nz]), np.array([px, py, pz])
                                    bounces = int(np.abs(n - p).sum() + np.abs(n).sum())
                                    if bounces == 0 or bounces > order:
                                        continue
                                    image = 2 * n * box + np.where(p == 1, -src, src)
                                    pos.append(image)
                                    amp.append(reflection**bounces)
        out.append((np.array(pos), np.array(amp)))
    return out
