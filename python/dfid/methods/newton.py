"""Beyond the thesis: norm-optimal (Gauss-Newton) ILC with run-to-run Anderson acceleration."""

from __future__ import annotations

import numpy as np

from .._arrays import as_signal, positive_float, positive_int, whole
from ..exceptions import ParameterError
from ..ident.lstsq import fit_lagged, lagged
from ..limits import DriveLimits
from ..models import FirModel
from ..operator import ModelOperator
from ..scaling import input_scale, output_weights
from . import planning
from .anderson import SecantHistory
from .base import checked_model
from .cg import inexact_cg
from .schedule import ScheduledCorrection, Stretch

__all__ = ["NewtonILC"]

#: The scheduled correction is dropped for the rest of a campaign once this many of its fits
#: in a row each explained less than :data:`SCHEDULE_IDLE_DB` of the miss they were
#: cross-checked on: on the 7-post car (whose tyres and dampers do not follow a measured
#: level) every fit explained nothing, and fitting it took up to a third of an update.
SCHEDULE_PATIENCE = 2
#: dB of the miss (see :meth:`dfid.methods.schedule.ScheduledCorrection.fit`).
SCHEDULE_IDLE_DB = -0.1
#: The floor under each line's ``ĜᴴĜ`` (relative to λmax) preconditioning a solve inside time
#: slices: cut at their edges, a barely transmitted line's inverse is mostly edge (a 20-minute
#: 7-post road's joins: 3 CG iterations predicted -0.2 dB with λ, -14.9 with this floor).
SLICE_FLOOR = 1e-4


class NewtonILC:
    """Gauss-Newton ILC: ``u ← u + α (ĜᵀĜ + λI)⁻¹ (Ĝᵀ e - λu)``, accelerated across runs.

    The normal equations are solved matrix-free by conjugate gradients on the model's
    Toeplitz operator (block FFT products), preconditioned by its circulant approximation
    ``(Ĝ(f)ᴴ Ĝ(f) + λ I)⁻¹`` per frequency line, applied on windowed half-overlapping blocks
    (:class:`dfid.convolution.WindowedCirculant`), so a few tens of iterations reach
    ``cg_tol`` for any conditioning and the memory does not grow with the record. MIMO
    plants are handled whole (no per-path steps).

    On a nonlinear rig the fixed linear model is only an approximation of the plant's
    tangent, and plain Gauss-Newton converges linearly at the rate of that mismatch. The
    measured runs are used to correct it: Anderson acceleration (``memory`` > 0) keeps the
    last few runs' updates and residuals and takes the combination that a multisecant
    (Broyden type-II) model of the rig predicts to cancel the residual. On a linear rig with
    an exact model it changes nothing; on the benches' stiffening springs it turns linear
    convergence into nearly superlinear.

    With ``refine`` the model itself is re-identified around the trajectory being learned:
    after each accepted run, an FIR correction is fitted by least squares to the last
    ``refine_runs`` run-to-run differences ``(Δu, Δy - Ĝ Δu)`` (ridge-regularized toward the
    identified model), so the Newton steps use the rig's average tangent along the target
    instead of the identification drive's linearization. Anderson acceleration and
    refinement are alternatives (a changing model breaks the secant history).

    The refit is time-invariant, and the rig's tangent is not: a stiffening spring's moves
    with the deflection along the run. With ``schedule`` > 0 the part of the last step's
    response change that the refitted model still missed is fitted as a function of the
    response level (:class:`dfid.methods.schedule.ScheduledCorrection`), and the next step
    asks the model for the error less the miss that correction predicts. On the thesis's
    nonlinear springs it turns the refit's linear rate into a few runs (the guide's
    "Choosing a method" has them per bench).

    A run whose error grew is rejected by the replication loop, which passes it to
    :meth:`rejected` and calls :meth:`relax`. With ``refine``, every rejected run refits the
    model to the overshoot it measured (the rejected drive minus the best one, and their
    responses); the campaign's first rejection keeps α, since the corrected model knows the
    direction the step overshot in (on the 7-post with a least-squares model, -51 dB in 10
    runs where halving α reached -37), and every later one halves it (keeping α each time
    kept overshooting on the harsh cubic). Without ``refine`` a rejection halves α and clears
    the secant history.

    Parameters
    ----------
    model : FirModel
    alpha : float
        Step on the Gauss-Newton direction, in (0, 1].
    ridge : float
        λ relative to λmax(ĜᵀĜ), as :class:`FreqILC`'s ``ridge``: holds back what the
        model barely transmits (where its inverse would amplify noise and model error; see
        ``penalize``). The default, 1e-8, is the acceptance matrix's worst-case choice
        (``benches/python/acceptance.py``; the guide's section on choosing defaults has the
        table): 1e-7 held the quarter car at a floor, 1e-9 inverted a noisy 7-post's noise.
    memory : int
        Runs kept for Anderson acceleration; 0 is plain Gauss-Newton.
    cg_tol : float
        Relative residual of the CG solve.
    cg_reduction : float
        The solve also stops once the model predicts the error energy at this fraction of
        the run's (1e-8: -80 dB), or stops improving (see :meth:`solve`): an inexact Newton
        step, which costs a fraction of an exact one and changes the next run little,
        since the rig's mismatch to the model is far above that. 0 solves to ``cg_tol``.
    cg_maxiter : int
        CG iterations per Newton step at most.
    refine : bool
        Re-identify the model from the runs (see above); turns Anderson acceleration off.
        The default: on targets nobody tuned for it is what converges (a race-lap target on
        the mild cubic with an LMS model: -83.6 dB in 10 runs, against -27.1 dB without).
        Without, Gauss-Newton with Anderson acceleration (plain with ``memory=0``).
    refine_runs : int
        Run-to-run differences used by each refit; the latest alone tracks the tangent best
        on the thesis benches.
    refine_ridge : float
        Ridge of the correction fits, relative to their regressors' energy.
    schedule : int
        Highest Hermite order of the scheduled correction (see above; with ``refine``); 0
        leaves the time-invariant refit alone. A campaign drops the correction once two
        fits in a row explained nothing (``history``'s ``schedule_db`` above -0.1 dB; None
        after; ``dfid.methods.newton.SCHEDULE_PATIENCE`` and ``SCHEDULE_IDLE_DB``): on the
        7-post car it never did, and its fit took up to a third of an update. A rejected run
        drops it too: fitted to one step, it did not carry over to the next (kept, on a
        20-minute 7-post road's 0.1 s joins, every later run was rejected: -25.7 dB after 8
        updates, against -30.6 dropped).
    schedule_taps : int, optional
        Length of its filters; by default the model's, capped at 4000 taps in all
        (``4000 // ((schedule + 1) n_outputs)``), which keeps its fit a few seconds at
        durability size.
    schedule_runs : int
        Run-to-run steps its fit takes: each refit adds the step it was fitted to (a
        rejected run's overshoot among them), and the last ``schedule_runs`` are kept (the
        loudest ``FIT_SAMPLES`` of each). The latest alone tracks the harsh cubic's tangent
        best.
    penalize : {"drive", "step"}
        What λ holds back. ``"drive"`` (the default): each step ``x`` minimises
        ``‖e - Ĝx‖² + λ‖u + x‖²``, the error the model predicts and the energy of the whole
        next drive, so that what the rig barely transmits cannot pile up from run to run
        until the drive runs into the actuators' stroke and rate. Its fixed point is the
        regularized inverse ``(ĜᵀĜ + λI)⁻¹ Ĝᵀ d``, which leaves a frequency where the
        model's gain is ``g`` at ``λ / (g² + λ)`` of the target: hence the small default λ.
        ``"step"`` (the classic norm-optimal ILC): ``‖e - Ĝx‖² + λ‖x‖²``, and the runs
        converge to the exact inverse where the model is exact, but nothing pulls back a
        drive that wanders where no output sees it: on the 7-post rough-road target the
        four pans drifted together below 0.1 Hz until one reached its stroke (the guide's
        7-post section has both, λ by λ).
    output_weights : {"target", None} or array_like, shape (N,)
        Per-output weights of the cost (see :func:`dfid.scaling.output_weights`).
    full_error : bool
        With time slices, minimise the error over the whole record (the drive still changes
        only inside the slices) instead of the in-slice error alone, so a correction cannot
        buy in-slice accuracy with error just after a slice.
    plan_limits : bool
        Plan each drive within the drive limits the replication loop plays it within (see
        :meth:`bound`): a proposal over them is clipped, and a second solve over the
        samples the clip left free makes up what the model predicts the clip cost; without,
        the loop clips the proposal and that part of the step is lost. Off by default: on
        the acceptance matrix's 7-post road loads it gave back 2-4 dB of the predicted
        error the clip costs but not of the measured, at 1.6 times the computing (the
        guide's limits section).
    """

    name = "Newton ILC"

    def __init__(
        self,
        model: FirModel,
        *,
        alpha: float = 1.0,
        ridge: float = 1e-8,
        memory: int = 5,
        cg_tol: float = 1e-8,
        cg_reduction: float = 1e-8,
        cg_maxiter: int = 100,
        refine: bool = True,
        refine_runs: int = 1,
        refine_ridge: float = 1e-4,
        schedule: int = 2,
        schedule_taps: int | None = None,
        schedule_runs: int = 1,
        penalize: str = "drive",
        output_weights: str | np.ndarray | None = "target",
        full_error: bool = False,
        plan_limits: bool = False,
    ) -> None:
        self.model = checked_model(model)
        self.full_error = bool(full_error)
        self.plan_limits = bool(plan_limits)
        self._limits: DriveLimits | None = None
        self.alpha = positive_float(alpha, "alpha")
        if self.alpha > 1:
            raise ParameterError(f"alpha must be in (0, 1], got {alpha}")
        self.ridge = positive_float(ridge, "ridge", allow_zero=True)
        self.memory = whole(memory, "memory")
        self.cg_tol = positive_float(cg_tol, "cg_tol")
        self.cg_reduction = positive_float(cg_reduction, "cg_reduction", allow_zero=True)
        self.cg_maxiter = positive_int(cg_maxiter, "cg_maxiter")
        self.refine = bool(refine)
        self.refine_runs = positive_int(refine_runs, "refine_runs")
        self.refine_ridge = positive_float(refine_ridge, "refine_ridge")
        self.schedule: int = whole(schedule, "schedule")
        budget = 4000 // ((self.schedule + 1) * self.model.n_outputs)
        self.schedule_taps: int = (
            max(1, min(self.model.n_taps, budget))
            if schedule_taps is None
            else positive_int(schedule_taps, "schedule_taps")
        )
        self.schedule_runs: int = positive_int(schedule_runs, "schedule_runs")
        if penalize not in ("drive", "step"):
            raise ParameterError(f'penalize must be "drive" or "step", got {penalize!r}')
        self.penalize: str = penalize
        self.output_weights: str | np.ndarray | None = output_weights
        if self.refine:
            self.memory = 0
        self.history: list[dict] = []

    def start(self, target: np.ndarray, fs: float, mask: np.ndarray | None = None) -> None:
        """Prepare the operator, its preconditioner and λ for ``target``.

        Parameters
        ----------
        target : ndarray, shape (samples, n_outputs)
        fs : float
        mask : ndarray of bool, shape (samples,), optional
            The adapted samples: the solve is confined to them.
        """
        d = as_signal(target, "target", self.model.n_outputs)
        k = d.shape[0]
        self.mask = np.ones(k, bool) if mask is None else np.asarray(mask, bool)
        self._support: np.ndarray | None = None if self.mask.all() else self.mask[:, None]
        # Everything runs in weighted output space (W e, W y) and scaled input space
        # (u = s v): the model becomes W Ĝ S, with each input's column of unit energy, so that
        # λ (relative to λmax) regularizes every actuator alike whatever its unit.
        self.weights = output_weights(d, self.output_weights)
        self.target = d
        taps = self.model.taps * self.weights[:, None, None]
        self.scale = input_scale(taps)
        self.weighted = FirModel(taps * self.scale[None, :, None], self.model.fs)
        self._use(self.weighted)
        self.op_base = self.op
        self._secants = SecantHistory(self.memory)
        self._runs: list[tuple[np.ndarray, np.ndarray]] = []
        self._overshoot: tuple[np.ndarray, np.ndarray] | None = None
        self._learned = False
        weighted_target = d * self.weights
        self._schedule = (
            ScheduledCorrection(
                weighted_target.mean(axis=0),
                weighted_target.std(axis=0),
                self.schedule,
                self.schedule_taps,
                self.refine_ridge,
                self.model.fs,
            )
            if self.refine and self.schedule
            else None
        )
        self._schedule_db: float | None = None
        self._idle_fits = 0
        self._stretches: list[Stretch] = []
        self.history = []

    def _use(self, model: FirModel) -> None:
        """Build the operator, λ and the preconditioner of ``model``."""
        k = self.mask.shape[0]
        self.op = ModelOperator(model, k)
        lam_max = self.op.lambda_max()
        self.lam = self.ridge * lam_max
        masked = SLICE_FLOOR if self._support is not None else 1e-12
        self._precond = self.op.preconditioner(max(self.lam, masked * lam_max))

    def _refit(self, steps: list[tuple[tuple, tuple]] | None = None) -> None:
        """Fit the model, then the scheduled correction, to run-to-run steps between runs
        ``(u, y)`` (scaled and weighted): by default those between the last accepted runs."""
        if steps is None:
            steps = list(zip(self._runs, self._runs[1:], strict=False))[-self.refine_runs :]
        if not steps:
            return
        changes, misses = [], []
        for a, b in steps:  # each step's Δu and Δy - Ĝ Δu, over its own record
            changes.append(b[0] - a[0])
            misses.append(b[1] - a[1])
            misses[-1] -= self.op_base.apply(changes[-1])
        du = changes[0] if len(steps) == 1 else np.concatenate(changes)
        miss = misses[0] if len(steps) == 1 else np.concatenate(misses)
        del changes, misses
        sums = lagged(du, miss, self.model.n_taps)
        del miss, du  # before the solve's (M Q)² normal matrix
        correction = fit_lagged(sums, self.refine_ridge, silent=True)
        self._use(FirModel(self.weighted.taps + correction, self.model.fs))
        if self._schedule is None:
            self._schedule_db = None
            return
        a, b = steps[-1]  # the step this refit adds to those kept from the last
        self._stretches.append(self._schedule.stretch(a, b, self.model.n_taps - 1))
        fitted = [self._schedule.step(s, self.op.model) for s in self._stretches]
        self._schedule_db = self._schedule.fit(fitted)
        # Only what the next fit reuses stays: at durability size a stretch is 65 MB.
        del self._stretches[: len(self._stretches) - (self.schedule_runs - 1)]
        self._idle_fits = self._idle_fits + 1 if self._schedule_db > SCHEDULE_IDLE_DB else 0
        if self._idle_fits >= SCHEDULE_PATIENCE:
            self._schedule = None
            self._stretches.clear()

    def _apply_precond(self, r: np.ndarray) -> np.ndarray:
        out = self._precond(r)
        if self._support is not None:
            out *= self._support
        return out

    def _normal(self, x: np.ndarray) -> np.ndarray:
        if self._support is None:
            return self.op.normal(x, self.lam)
        x = x * self._support
        out = self.op.normal(x)
        out *= self._support
        out += self.lam * x
        return out

    def solve(
        self,
        rhs: np.ndarray,
        energy: float | None = None,
        drive: np.ndarray | None = None,
        support: np.ndarray | None = None,
    ) -> tuple[np.ndarray, int, float, float | None]:
        """:func:`dfid.methods.cg.inexact_cg` for ``(ĜᵀĜ + λI) x = rhs`` over the adapted
        samples, to ``cg_tol`` or an inexact Newton step (``cg_reduction``).

        Parameters
        ----------
        rhs : ndarray, shape (samples, n_inputs)
        energy : float, optional
            ``‖e‖²`` of the error behind ``rhs``.
        drive : ndarray, shape (samples, n_inputs), optional
            The drive ``u`` whose energy ``rhs`` penalizes (see ``penalize``).
        support : ndarray of bool, shape (samples, n_inputs), optional
            The samples of each input the solve may change (within the adapted ones); by
            default all of them.

        Returns
        -------
        x : ndarray, shape (samples, n_inputs)
        iterations : int
        residual : float
            Relative residual reached.
        predicted : float or None
            ``J(x) / ‖e‖²``, the error the model predicts after the step (with ``energy``).
        """
        if support is not None:
            outer = self._support
            self._support = support if outer is None else support & outer
            try:
                return self.solve(rhs, energy, drive)
            finally:
                self._support = outer
        return inexact_cg(
            self._normal,
            self._apply_precond,
            rhs if self._support is None else rhs * self._support,
            tol=self.cg_tol,
            maxiter=self.cg_maxiter,
            energy=energy,
            reduction=self.cg_reduction,
            drive=drive,
            lam=self.lam,
        )

    def update(self, drive: np.ndarray, response: np.ndarray, error: np.ndarray) -> np.ndarray:
        """The next drive: a Gauss-Newton step, Anderson-combined with the last runs.

        Parameters
        ----------
        drive : ndarray, shape (samples, n_inputs)
        response : ndarray, shape (samples, n_outputs)
        error : ndarray, shape (samples, n_outputs)
        """
        if self.full_error:
            error = self.target - response
        drive = drive / self.scale
        if self.refine:
            if not self._runs or not np.array_equal(self._runs[-1][0], drive):
                self._runs.append((drive.copy(), response * self.weights))
                del self._runs[: -(self.refine_runs + 1)]
                self._refit()
                # The next refit's steps start from the runs kept here; the oldest has had
                # its last: at durability size each run is a fifth of a gigabyte.
                del self._runs[: -self.refine_runs]
            elif self._overshoot is not None:
                self._refit([(self._runs[-1], self._overshoot)])
            self._overshoot = None
        weighted = error * self.weights
        if self._schedule is not None:
            self._schedule.subtract(self._runs[-1][1], weighted)  # the run updated from
        energy = float(np.vdot(weighted, weighted))
        rhs = self.op.adjoint(weighted)
        planning = self.plan_limits and self._limits is not None
        if not planning:
            del weighted
        held = None
        if self.penalize == "drive":  # λ‖u + x‖²: (ĜᵀĜ + λI) x = Ĝᵀe - λu (solve masks it)
            held = drive
            rhs -= self.lam * held
        step, iterations, residual, predicted = self.solve(rhs, energy, held)
        del rhs
        f = step
        f *= self.alpha  # the fixed-point residual g(u) - u
        if self.memory:
            self._secants.add(drive, f)
        nxt = drive + f
        used = len(self._secants)
        if used:
            nxt -= self._secants.correction(f)
        self.history.append(
            {
                "cg_iterations": iterations,
                "cg_residual": residual,
                "predicted_db": None
                if predicted is None
                else float(10 * np.log10(max(predicted, 1e-300))),
                "alpha": self.alpha,
                "secants": used,
                "schedule_db": self._schedule_db,
            }
        )
        out = nxt * self.scale
        del nxt
        self.history[-1].update(clip_db=None, limits_db=None, plan_iterations=0)
        if planning:
            out = self._within(out, drive, weighted)
        return out

    def bound(self, limits: DriveLimits | None) -> None:
        """The limits the drives will be played within (the replication loop's), for
        ``plan_limits``; None: none.

        Parameters
        ----------
        limits : DriveLimits or None
        """
        self._limits = limits

    def _within(self, proposal: np.ndarray, drive: np.ndarray, error: np.ndarray) -> np.ndarray:
        """``proposal`` planned within the limits (:func:`dfid.methods.planning.within`):
        the error it predicts is ``‖e - Ĝ(w - u)‖²`` and what the clip removed, ``r``, is
        given back by ``‖Ĝr - Ĝx‖² + λ‖x‖²`` over the free samples. ``drive`` is the scaled
        drive ``u`` updated from, ``error`` its weighted error ``e``."""
        limits, fs = self._limits, self.model.fs
        if limits is None or not limits.violations(proposal, fs):
            return proposal

        def predicted(w: np.ndarray) -> float:
            left = error - self.op.apply(w / self.scale - drive)
            return float(np.vdot(left, left))

        def give_back(removed: np.ndarray, free: np.ndarray) -> tuple[np.ndarray, int]:
            lost = self.op.apply(removed / self.scale)
            energy = float(np.vdot(lost, lost))
            x, iterations, _, _ = self.solve(self.op.adjoint(lost), energy, support=free)
            x *= self.scale
            return x, iterations

        best, record = planning.within(limits, fs, proposal, predicted, give_back)
        self.history[-1].update(record)
        return best

    def retarget(self, target: np.ndarray) -> None:
        """A level ramp stepped the target up: the weights (set by the target's shape) and
        everything learned stay.

        Parameters
        ----------
        target : ndarray, shape (samples, n_outputs)
        """
        self.target = as_signal(target, "target", self.model.n_outputs)

    def rejected(self, drive: np.ndarray, response: np.ndarray) -> None:
        """Keep a rejected run for the next refit (with ``refine``); drop the scheduled correction.

        Parameters
        ----------
        drive : ndarray, shape (samples, n_inputs)
            The drive that was played.
        response : ndarray, shape (samples, n_outputs)
            Its measured response.
        """
        self._schedule = None
        self._stretches.clear()
        if self.refine and self._runs:
            u = drive / self.scale
            if np.any(u != self._runs[-1][0]):  # a null step teaches nothing
                self._overshoot = (u, response * self.weights)

    def relax(self, factor: float) -> None:
        """Scale α by ``factor`` and forget the secant history; with ``refine``, the
        campaign's first rejection keeps α when :meth:`rejected` gave the refit the
        overshoot.

        Parameters
        ----------
        factor : float
        """
        factor = positive_float(factor, "factor")
        if self._overshoot is not None and not self._learned:
            self._learned = True
            return
        self.alpha *= factor
        self._secants.clear()
