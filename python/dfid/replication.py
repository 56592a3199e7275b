"""The replication loop step by step (:class:`Replication`), which :func:`dfid.replicate`
runs: every argument checked before the rig moves, then play, screen, propose, judge. It is
:func:`dfid.replicate`'s engine, not an interface: call :func:`dfid.replicate`."""

from __future__ import annotations

import sys
from collections.abc import Sequence

import numpy as np

from ._arrays import as_signal, positive_float, positive_int, warn_user
from .exceptions import DivergenceError, ParameterError, ShapeError
from .gate import MeasurementGate
from .latency import lag_of
from .limits import ResponseLimits, intersect, within_slices
from .metrics import Criterion, max_abs_error, nee_db
from .models import FirModel
from .outcome import (
    ClipWarning,
    ConvergenceWarning,
    LagWarning,
    ReplicationResult,
    ResponseWarning,
    slice_mask,
)
from .reach import check as reach_check
from .rig import Rig
from .threads import alongside

__all__ = ["Replication"]


def _forward_model(method) -> FirModel | None:
    """The method's model of the rig, if it has one (``model``, or an FIR ``frf``)."""
    for name in ("model", "frf"):
        candidate = getattr(method, name, None)
        if isinstance(candidate, FirModel):
            return candidate
    return None


def _check_fits(method, rig: Rig) -> FirModel | None:
    """Refuse a method whose model (or inverse) was made for another rig: another sample
    rate or other channels. Returns its forward model, if it has one."""
    forward = _forward_model(method)
    inverse = getattr(method, "inverse", None)
    for what, model, shape in (
        ("model", forward, (rig.n_outputs, rig.n_inputs)),
        (
            "inverse",
            inverse if isinstance(inverse, FirModel) else None,
            (rig.n_inputs, rig.n_outputs),
        ),
    ):
        if model is None:
            continue
        if not np.isclose(model.fs, rig.fs, rtol=1e-9):
            raise ParameterError(
                f"the method's {what} is sampled at {model.fs:g} Hz but the rig at {rig.fs:g} Hz"
            )
        if (model.taps.shape[0], model.taps.shape[1]) != shape:
            raise ShapeError(
                f"the method's {what} is {model.taps.shape[0]}x{model.taps.shape[1]} but the "
                f"rig needs {shape[0]}x{shape[1]} (outputs x inputs)"
            )
    return forward


class Replication:
    """:func:`replicate`'s loop, step by step: :meth:`play` a drive within the limits and
    measure it through the gate, :meth:`screen` the response limits, :meth:`propose` the
    method's next drive while the last run is reported, :meth:`judge` the run (accept it,
    or reject it and relax the step), and :meth:`end_before` a run when the campaign is
    over. Every argument is checked in the constructor, before the rig moves."""

    def __init__(self, rig: Rig, method, target: object, iterations: int, **options) -> None:
        if not (
            callable(getattr(method, "start", None)) and callable(getattr(method, "update", None))
        ):
            raise ParameterError(
                f"method must be a dfid method (start() and update()), got {type(method).__name__}"
            )
        self.rig, self.method = rig, method
        d = as_signal(target, "target", rig.n_outputs)
        if not np.any(d):
            raise ParameterError("the target is all zeros: there is nothing to replicate")
        self.k, self.fs = d.shape[0], positive_float(rig.fs, "the rig's fs")
        self.tol_db = _tol_db(options["tol_db"])
        self.iterations = positive_int(iterations, "iterations")
        self.max_relaxations = positive_int(options["max_relaxations"], "max_relaxations")
        self.relax_tol = positive_float(options["relax_tol"], "relax_tol", allow_zero=True)
        self.relax = options["relax"]
        drive = options["drive"]
        u = (
            np.zeros((self.k, rig.n_inputs))
            if drive is None
            else as_signal(drive, "drive", rig.n_inputs)
        )
        if u.shape[0] != self.k:
            raise ShapeError(f"drive has {u.shape[0]} samples but target has {self.k}")
        self.u = u
        self.limits = intersect(
            getattr(rig, "limits", None), options["limits"], channels=rig.n_inputs
        )
        self.forward = _check_fits(method, rig)
        self.reach = None
        if (
            self.forward is not None
            and self.limits is not None
            and not getattr(rig, "replaying", False)
        ):
            self.reach = reach_check(
                self.forward, d, self.limits, names=getattr(rig, "input_names", None)
            )
        self.check_lag = self.forward is not None and not getattr(rig, "aligned", False)
        self.mask = slice_mask(options["slices"], self.k, self.fs)
        self.keep = self.mask[:, None]
        self.whole = bool(self.mask.all())  # no slices: skip the masking products on every run
        self.clip = options["clip"]
        if self.clip not in ("updates", True, False):
            raise ParameterError(f'clip must be "updates", True or False, got {self.clip!r}')
        self.gate = options["gate"]
        if self.gate is not None and not isinstance(self.gate, MeasurementGate):
            raise ParameterError("gate must be a dfid.MeasurementGate or None")
        self.response_limits = options["response_limits"]
        if self.response_limits is not None:
            if not isinstance(self.response_limits, ResponseLimits):
                raise ParameterError("response_limits must be a dfid.ResponseLimits")
            self.response_limits.check_channels(rig.n_outputs)
        self.forced = {int(r) for r in options["reject"]}
        self.levels = _ramp(options["ramp"], self.iterations)
        self.callback, self.progress, self.stop = (
            options["callback"],
            options["progress"],
            options["stop"],
        )
        self.full, self.level = d, float(self.levels[0])
        self.d = d if self.level == 1.0 else self.level * d
        self.clipped: list[int] = []
        self.gate_events: list[dict] = []
        self.events: list[dict] = []
        self.relaxations: list[dict] = []
        self.last: tuple | None = None  # the last measurement passed: drive, response
        self.pending: tuple | None = None  # the run played and not yet reported
        self.status, self.message = 1, f"used the budget of {self.iterations} rig runs"
        self.rejected_in_a_row = 0

    def run(self) -> ReplicationResult:
        """Run 0, then the updates until the campaign ends; what it produced."""
        self.first()
        for run in range(1, self.iterations + 1 if not self.aborted else 1):
            if not self.next(run):
                break
        self.report_pending()
        if self.status == 1 and self.tol_db is not None:
            warn_user(
                f"replicate: {self.message} before reaching {self.tol_db} dB", ConvergenceWarning
            )
        return self.result()

    def first(self) -> None:
        """Start the method and play run 0 (the initial drive)."""
        bound = getattr(self.method, "bound", None)
        if callable(bound):  # clip=False asks for a proposal over the limits to raise
            bound(self.limits if self.clip is not False else None)
        self.method.start(self.d, self.fs, self.mask)
        self.u, self.y = self.play(self.u, 0)
        self.aborted = self.screen(0, self.y)
        self.e = self.d - self.y
        self.nees = [nee_db(self.e, self.d)]
        self.maxes = [max_abs_error(self.e)]
        self.accepted = [True]
        target_energy = self.channel_energy(self.d)
        self.scale = 1.0 / np.where(target_energy > 0, target_energy, 1.0)
        self.energy = self.error_energy(self.e)
        self.met = self.stop_met(self.y)
        if self.aborted:
            self.status, self.message = 4, _abort_message(0, self.events)
        # The run just played, reported (the callback: a session writes and scores it)
        # while the method computes the next drive from it: both only read it.
        self.pending = (0, True, self.u, self.y)

    def next(self, run: int) -> bool:
        """One update and its run; False when the campaign is over."""
        end = self.end_before(run)
        if end is not None:
            halted = self.report_pending()
            self.status, self.message = self._halted(run) if halted else end
            return False
        proposal = self.propose(run)
        if proposal is None:
            return False
        proposal, y_new = self.play(proposal, run)
        return self.judge(run, proposal, y_new)

    def end_before(self, run: int) -> tuple[int, str] | None:
        """Why the campaign ends before ``run``, or None; a step up the ramp is taken here."""
        if (
            self.level == 1.0
            and self.tol_db is not None
            and np.all(_last_accepted(self.nees, self.accepted) <= self.tol_db)
        ):
            return 0, f"reached {self.tol_db} dB NEE on every output"
        if self.met:
            return 0, f"met the stop criterion ({self.stop})"
        if run == self.iterations:
            return self.status, self.message
        if self.levels[run] != self.level:
            # A step up the ramp: the method and the acceptance test see the new level,
            # once the last run is reported (its callback may stop the campaign first).
            if self.report_pending():
                return self._halted(run)
            self.level = float(self.levels[run])
            self.d = self.full if self.level == 1.0 else self.level * self.full
            retarget = getattr(self.method, "retarget", None)
            if retarget is not None:
                retarget(self.d)
            self.e = self.d - self.y
            self.energy = self.error_energy(self.e)
            self.met = self.stop_met(self.y)
        return None

    def propose(self, run: int) -> np.ndarray | None:
        """The method's next drive, computed while the last run is reported; None when the
        report's callback stopped the campaign."""
        e = self.e if self.whole else self.e * self.keep
        with alongside(self.method.update, *_read_only(self.u, self.y, e)) as update:
            halted = self.report_pending()
        if halted:
            self.status, self.message = self._halted(run)
            return None
        proposal = as_signal(update.result(), "drive", self.rig.n_inputs)
        if not np.isfinite(np.einsum("km,km->", proposal, proposal)):
            raise DivergenceError(
                f"run {run}: the method proposed a drive of unbounded energy (peak "
                f"{np.abs(proposal).max():.3g}); its step is far too large. Nothing was played"
            )
        return proposal if self.whole else np.where(self.keep, proposal, self.u)

    def judge(self, run: int, proposal: np.ndarray, y_new: np.ndarray) -> bool:
        """Score run ``run``; accept it, or reject it and relax the method's step. False
        when the campaign is over (an abort, or too many rejections in a row)."""
        e_new = self.d - y_new
        if not np.isfinite(e_new).all():
            raise DivergenceError(f"run {run}: the rig's response is not finite")
        if self.check_lag and self.forward is not None:
            self.check_lag = False  # the first run with a drive tells
            self.warn_lag(self.forward, proposal, y_new)
        self.nees.append(nee_db(e_new, self.d))
        self.maxes.append(max_abs_error(e_new))
        energy_new = self.error_energy(e_new)
        self.aborted = self.screen(run, y_new)
        ok = not self.relax or energy_new <= (1.0 + self.relax_tol) * self.energy
        ok = ok and not self.aborted and run not in self.forced
        self.accepted.append(ok)
        self.pending = (run, ok, proposal, y_new)
        if ok:
            self.u, self.y, self.e, self.energy = proposal, y_new, e_new, energy_new
            self.rejected_in_a_row = 0
            self.met = self.stop_met(self.y)
            return True
        del e_new  # a record's worth, not needed past here
        learn = getattr(self.method, "rejected", None)
        if learn is not None:
            learn(proposal, y_new)
        self.method.relax(0.5)
        self.relaxations.append({"run": run, "factor": 0.5, "nee_db": self.nees[-1].copy()})
        self.rejected_in_a_row += 1
        if self.aborted:
            self.status, self.message = 4, _abort_message(run, self.events)
            return False
        if self.rejected_in_a_row >= self.max_relaxations:
            self.status = 2
            self.message = (
                f"{self.max_relaxations} runs in a row made the error grow; "
                f"step shrunk {2**self.max_relaxations}x"
            )
            return False
        return True

    def play(self, u: np.ndarray, run: int) -> tuple[np.ndarray, np.ndarray]:
        """Play ``u`` within the limits and measure it through the gate: the drive played
        (clipped, if it had to be) and the response."""
        u = self.within_limits(u, run)
        rig = self.rig
        if self.gate is None or getattr(rig, "replaying", False):
            y = as_signal(rig.run(u), "response", rig.n_outputs)
        else:
            y, record = self.gate.acquire(
                rig, u, model=self.forward, last=self.last, what=f"run {run}"
            )
            if record["retries"]:
                self.gate_events.append(
                    {"run": run, "retries": record["retries"], "failed": record["failed"]}
                )
        if np.any(u) and y.shape == (self.k, rig.n_outputs):
            self.last = (u, y)
        if y.shape[0] != self.k:
            raise ShapeError(f"the rig returned {y.shape[0]} samples for a {self.k}-sample drive")
        return u, y

    def within_limits(self, u: np.ndarray, run: int) -> np.ndarray:
        """``u``, or ``u`` clipped to the limits where ``clip`` allows; refuses the rest."""
        limits, fs = self.limits, self.fs
        if limits is None or not limits.violations(u, fs):
            return u
        if self.clip is False or (self.clip == "updates" and run == 0):
            limits.check(u, fs)
        broken = "; ".join(map(str, limits.violations(u, fs)[:3]))
        u = limits.clip(u, fs)
        if not self.whole:
            u = within_slices(u, self.u, self.mask, limits, fs)
        limits.check(u, fs)  # a clip that cannot satisfy every limit still refuses
        if not self.clipped:
            warn_user(
                f"replicate: run {run}'s drive was clipped to the limits ({broken}); "
                "later clips are listed in the result's `clipped`",
                ClipWarning,
            )
        self.clipped.append(run)
        return u

    def screen(self, run: int, y: np.ndarray) -> bool:
        """Check the response limits; True when the run must abort."""
        if self.response_limits is None or run in self.forced:
            return False
        found = self.response_limits.violations(y)
        if not found:
            return False
        warns = [str(v) for v in found if v.level == "warning"]
        aborts = [str(v) for v in found if v.level == "abort"]
        if warns and not any(ev["warnings"] for ev in self.events):
            warn_user(
                f"replicate: run {run}'s response is over a warning level "
                f"({'; '.join(warns[:3])}); later ones are listed in the result's "
                "`response_events`",
                ResponseWarning,
            )
        self.events.append({"run": run, "warnings": warns, "aborts": aborts})
        return bool(aborts)

    def warn_lag(self, model: FirModel, drive: np.ndarray, response: np.ndarray) -> None:
        lag = lag_of(response, model, drive, self.fs)
        if lag is not None and abs(lag) > 1:
            warn_user(
                f"replicate: the rig's response lags the model's prediction by {lag:+.0f} "
                "samples; the updates will chase a shifted error. Align each measurement "
                "(dfid.acoustic.AlignedRig, or acoustic.measured_in_the_loop), or "
                "re-identify the model on this rig",
                LagWarning,
            )

    def channel_energy(self, x: np.ndarray) -> np.ndarray:
        x = x if self.whole else x * self.keep
        return np.einsum("kc,kc->c", x, x)

    def error_energy(self, err: np.ndarray) -> float:
        """The error's energy within the slices, each output's over its target's."""
        return float(self.channel_energy(err) @ self.scale)

    def stop_met(self, y: np.ndarray) -> bool:
        if self.stop is None or self.level != 1.0:
            return False
        if isinstance(self.stop, Criterion):
            return self.stop.met(y, self.d, self.fs)
        return bool(self.stop(y, self.d, self.fs))

    def report_pending(self) -> bool:
        """Report the run not yet reported; whether its callback stops the campaign."""
        halted = self.report(*self.pending) if self.pending is not None else False
        self.pending = None
        return halted

    def report(self, run: int, ok: bool, u: np.ndarray, y: np.ndarray) -> bool:
        if self.progress:
            worst = float(np.max(self.nees[-1]))
            flag = "" if ok else "  (rejected)"
            print(f"[dfid] run {run:4d}  NEE {worst:8.2f} dB{flag}", file=sys.stderr, flush=True)
        if self.callback is None:
            return False
        u, y = _read_only(u, y)
        info = {
            "nee_db": self.nees[-1],
            "accepted": ok,
            "clipped": bool(self.clipped) and self.clipped[-1] == run,
            "aborted": self.aborted,
            "level": float(self.levels[run]),
            "response_events": [ev for ev in self.events if ev["run"] == run],
            "gate": next((ev for ev in self.gate_events if ev["run"] == run), None),
            "reach": self.reach.findings if self.reach is not None and run == 0 else [],
            "drive": u,
            "response": y,
        }
        return bool(self.callback(run, info))

    @staticmethod
    def _halted(run: int) -> tuple[int, str]:
        return 3, f"stopped by the callback after run {run - 1}"

    def result(self) -> ReplicationResult:
        runs = len(self.nees)
        return ReplicationResult(
            drive=self.u,
            response=self.y,
            error=self.e,
            nee_db=np.array(self.nees),
            max_abs_error=np.array(self.maxes),
            accepted=np.array(self.accepted),
            runs=runs,
            status=self.status,
            message=self.message,
            relaxations=self.relaxations,
            clipped=self.clipped,
            response_events=self.events,
            gate_events=self.gate_events,
            reach=self.reach,
            levels=self.levels[:runs].copy(),
            history=list(getattr(self.method, "history", [])),
        )


def _tol_db(tol_db: float | None) -> float | None:
    if tol_db is None:
        return None
    tol_db = float(tol_db)
    if not np.isfinite(tol_db):
        raise ParameterError(f"tol_db must be a finite level in dB, got {tol_db}")
    return tol_db


def _read_only(*arrays: np.ndarray) -> tuple[np.ndarray, ...]:
    """Views of ``arrays`` that refuse writes: what a method updates from while the run is
    reported alongside."""
    views = tuple(a.view() for a in arrays)
    for v in views:
        v.flags.writeable = False
    return views


def _ramp(ramp: Sequence[float] | None, iterations: int) -> np.ndarray:
    """Each run's level, ``(iterations,)``: run 0 shares run 1's."""
    levels = np.ones(iterations)
    if ramp is None:
        return levels
    r = np.atleast_1d(np.asarray(ramp, dtype=float))
    if r.ndim != 1 or r.size == 0:
        raise ParameterError(f"ramp must be a non-empty list of levels, got {ramp!r}")
    if not np.all((r > 0) & (r <= 1)):
        raise ParameterError(f"every ramp level must be in (0, 1], got {r.tolist()}")
    if np.any(np.diff(r) < 0):
        raise ParameterError(f"ramp levels must not decrease, got {r.tolist()}")
    n = min(r.size, iterations - 1)
    levels[1 : 1 + n] = r[:n]
    levels[0] = levels[1] if iterations > 1 else r[0]
    return levels


def _abort_message(run: int, events: list[dict]) -> str:
    aborts = events[-1]["aborts"]
    more = f" and {len(aborts) - 3} more" if len(aborts) > 3 else ""
    return f"aborted: run {run}'s response went over an abort level ({'; '.join(aborts[:3])}{more})"


def _last_accepted(nees: list[np.ndarray], accepted: list[bool]) -> np.ndarray:
    """The NEE of the last accepted run."""
    for value, ok in zip(reversed(nees), reversed(accepted), strict=True):
        if ok:
            return value
    return nees[0]
