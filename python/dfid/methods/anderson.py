"""Anderson acceleration across runs: the secant history of a fixed-point iteration
``u ← u + f(u)`` and the multisecant (Broyden type-II) combination it predicts cancels the
residual."""

from __future__ import annotations

import numpy as np


class SecantHistory:
    """The last ``memory`` run-to-run differences of drive and residual.

    They are kept in float32 (the last run in full): at durability size each is a whole
    drive, and the differences need no more. Products accumulate in float64.

    Parameters
    ----------
    memory : int
        Differences kept, > 0.
    """

    def __init__(self, memory: int) -> None:
        self.memory = int(memory)
        self.last: tuple[np.ndarray, np.ndarray] | None = None
        self.du: list[np.ndarray] = []
        self.df: list[np.ndarray] = []

    def __len__(self) -> int:
        return len(self.df)

    def add(self, drive: np.ndarray, f: np.ndarray) -> None:
        """Record the residual ``f`` of ``drive``; the same drive again replaces its
        residual.

        Parameters
        ----------
        drive, f : ndarray, shape (samples, n_inputs)
        """
        if self.last is not None and np.array_equal(self.last[0], drive):
            if self.df:
                self.df[-1] += (f - self.last[1]).astype(np.float32)
            self.last = (self.last[0], f)
            return
        if self.last is not None:
            self.du.append((drive - self.last[0]).astype(np.float32))
            self.df.append((f - self.last[1]).astype(np.float32))
            del self.du[: -self.memory]
            del self.df[: -self.memory]
        self.last = (drive.copy(), f)

    def correction(self, f: np.ndarray) -> np.ndarray:
        """``(ΔU + ΔF) γ`` with ``γ = argmin ‖f - ΔF γ‖``, from the small Gram matrix of the
        differences (never a stack of them), singular values below 1e-10 of the largest cut.

        Parameters
        ----------
        f : ndarray, shape (samples, n_inputs)

        Returns
        -------
        ndarray, shape (samples, n_inputs)
            What to subtract from ``u + f``.
        """

        def dot(a: np.ndarray, b: np.ndarray) -> float:
            return float(np.einsum("km,km->", a, b, dtype=np.float64))

        gram = np.array([[dot(a, b) for b in self.df] for a in self.df])
        rhs = np.array([dot(d, f) for d in self.df])
        lam, vec = np.linalg.eigh(gram)
        keep = lam > 1e-20 * max(lam.max(), 1e-300)
        gamma = vec[:, keep] @ ((vec[:, keep].T @ rhs) / lam[keep])
        out = np.zeros_like(f)
        for g, du, df in zip(gamma, self.du, self.df, strict=True):
            out += g * du
            out += g * df
        return out

    def clear(self) -> None:
        """Forget everything (the step size changed)."""
        self.last = None
        self.du.clear()
        self.df.clear()
