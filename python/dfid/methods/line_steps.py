"""PT-Fx-LMS's per-line step (its ``"line"`` and ``"gram"`` rules) and the floor under it,
which a trust region moves from run to run."""

from __future__ import annotations

import numpy as np

from ..convolution import WindowedCirculant
from ..metrics import welch
from ..operator import ModelOperator, line_block, symbol

__all__ = [
    "FLOOR_RANGE",
    "FLOOR_STEP",
    "LINE_FLOOR",
    "LINE_TARGET_SHARE",
    "NULL_SHARE",
    "LineSteps",
    "TRUST",
]

#: The floor under ``σ(Ĝ(f))²`` a campaign starts from, relative to λmax: lines (and, with
#: ``"gram"``, directions within a line) the model transmits 20 dB below its strongest take
#: at most 10² times the strongest one's step.
LINE_FLOOR = 1e-2
#: The lowest and highest floor the trust region moves the floor between.
FLOOR_RANGE = (1e-8, 1.0)
#: The factor the floor moves by after a run.
FLOOR_STEP = 10.0
#: The share of the error's predicted fall that a run must achieve for the floor to fall
#: (above the first) or that it must miss for the floor to rise (below the second).
TRUST = (0.75, 0.25)
#: A direction of a line whose ``σ²`` is at most this share of the line's largest is one
#: the line does not transmit (a rig of more inputs than outputs has such a direction on
#: every line).
NULL_SHARE = 1e-9
#: Lines whose target power is below this share of the target's strongest line keep the
#: whole-band step: where the target asks for nothing a larger step only amplifies the
#: model's errors (and a target's onset, which is broadband).
LINE_TARGET_SHARE = 1e-4


def _target_lines(target: np.ndarray, weights: np.ndarray, size: int, fs: float) -> np.ndarray:
    """The power of the target, output ``i`` weighted by ``weights[i]``, on the
    ``size // 2 + 1`` lines, summed over outputs, relative to its largest line."""
    if target.shape[0] >= size:
        power = welch(target, fs, size)[1] @ weights**2
    else:
        power = (np.abs(np.fft.rfft(target, n=size, axis=0)) ** 2) @ weights**2
    top = power.max()
    return power / top if top > 0 else np.ones_like(power)


class LineSteps:
    """The step ``safety · 2 / (σmax(Ĝ(f))² + floor · λmax)`` per line (``"line"``) or
    ``safety · 2 (Ĝ(f)ᴴĜ(f) + floor · λmax I)⁻¹`` (``"gram"``) on the lines that carry the
    target's energy, and the whole-band step ``safety · 2 / λmax`` on the others.

    With ``adaptive``, the floor is a trust region's (Levenberg-Marquardt's damping): after
    each accepted run, :meth:`judge` compares the fall of the error the run achieved with
    the fall the model predicted for the drive it played. Where the model is borne out the
    floor falls by :data:`FLOOR_STEP` and the weak directions get longer steps; where it is
    not, or the run was rejected, it rises; after a rejection it never falls to the floor
    of the step rejected again. A fixed floor either starves the directions a
    plant transmits weakly (a 6 × 6 road stalls at -2 dB) or, set low, lets a model's error
    there break a nonlinear car's runs.

    The step inverts each line of an endless record's operator. A record's start cuts off
    the gradient before it (what the error just after the start asks of the drive just
    before it), and the inverse of a cut gradient is not the cut inverse: on a 6 × 6 plant
    of condition 160, a drive impulse at the start came back from one step 10⁴ times as
    large at a floor of 10⁻⁶, and 350 times at 10⁻⁴ (a run 36 dB worse). So the gradient
    is taken over the record extended by half a block before its start, the step is
    computed over that, and the extension is dropped (a drive is at rest before it starts).

    Parameters
    ----------
    op : ModelOperator
        The weighted, input-scaled model's operator over the record.
    target : ndarray, shape (samples, n_outputs)
        The adapted samples of the target.
    weights : ndarray, shape (n_outputs,)
    fs : float
    rule : {"line", "gram"}
    safety : float
    floor : float
        The floor to start from, relative to λmax.
    adaptive : bool
    """

    def __init__(
        self,
        op: ModelOperator,
        target: np.ndarray,
        weights: np.ndarray,
        fs: float,
        rule: str,
        safety: float,
        floor: float,
        adaptive: bool,
    ) -> None:
        self.size = line_block(op.model.n_taps, op.samples)
        g = symbol(op.model.taps, self.size)
        gram = np.einsum("fnm,fnk->fmk", g.conj(), g)
        self.lam = op.lambda_max()
        self.carried = _target_lines(target, weights, self.size, fs) >= LINE_TARGET_SHARE
        self.rule, self.safety = rule, safety
        self.floor, self.adaptive = float(floor), bool(adaptive)
        self.lowest = FLOOR_RANGE[0]
        if rule == "gram":
            self.values, self.vectors = np.linalg.eigh(gram[self.carried])
        else:
            self.values = np.linalg.eigvalsh(gram)[self.carried, -1:]
        self.n_inputs = gram.shape[1]
        self.op = op
        # A periodic record has no start to extend. Before the start, the gradient reaches
        # back one model length: a record of lead + taps samples holds all of it.
        self.lead = 0 if op.wrap else self.size // 2
        self.head = ModelOperator(op.model, self.lead + op.model.n_taps)
        self.operator = self._operator()

    def _operator(self) -> WindowedCirculant:
        whole = self.safety * 2.0 / self.lam
        shrunk = self.safety * 2.0 / (self.values + self.floor * self.lam)
        # Directions a line does not transmit at all (a rig of more inputs than outputs)
        # take the whole-band step: the gradient has nothing there but what the windows
        # leak from the neighbouring lines, which 1 / floor would blow up.
        null = self.values <= NULL_SHARE * self.values.max(axis=1, keepdims=True)
        shrunk = np.where(null, whole, shrunk)
        if self.rule == "gram":
            eye = np.eye(self.n_inputs)
            steps = np.broadcast_to(whole * eye, (self.carried.size, *eye.shape)).astype(complex)
            v = self.vectors
            steps[self.carried] = np.einsum("fik,fk,fjk->fij", v, shrunk, v.conj())
            return WindowedCirculant(steps, self.size)
        step = np.full(self.carried.size, whole)
        step[self.carried] = shrunk[:, 0]
        return WindowedCirculant(step[:, None, None], self.size)

    def __call__(self, error: np.ndarray) -> np.ndarray:
        """The step for ``error``, in the operator's weighted output units.

        Parameters
        ----------
        error : ndarray, shape (samples, n_outputs)

        Returns
        -------
        ndarray, shape (samples, n_inputs)
            In the operator's scaled drive units.
        """
        lead, q = self.lead, self.op.model.n_taps
        gradient = self.op.adjoint(error)
        if lead:
            start = np.zeros((lead + q, error.shape[1]))
            start[lead : lead + min(q, error.shape[0])] = error[:q]
            gradient = np.concatenate([self.head.adjoint(start)[:lead], gradient])
        return self.operator(gradient)[lead:]

    def judge(self, achieved: float, predicted: float) -> None:
        """Move the floor after an accepted run: the error's energy fell by ``achieved``
        where the model predicted ``predicted``.

        Parameters
        ----------
        achieved, predicted : float
        """
        if not self.adaptive or predicted <= 0.0:
            return
        ratio = achieved / predicted
        if ratio > TRUST[0]:
            self._move(1.0 / FLOOR_STEP)
        elif ratio < TRUST[1]:
            self._move(FLOOR_STEP)

    def rejected(self) -> None:
        """The run made the error grow: the floor rises, and never falls back to where it
        was (a step at that floor went further than the model could back)."""
        if self.adaptive:
            self._move(FLOOR_STEP)
            self.lowest = self.floor

    def _move(self, factor: float) -> None:
        floor = float(np.clip(self.floor * factor, self.lowest, FLOOR_RANGE[1]))
        if floor != self.floor:
            self.floor = floor
            self.operator = self._operator()
