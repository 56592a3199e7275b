"""A campaign's runs recorded as they are made: the replay of a resumed session's runs, Ctrl-C
that stops after the current run, and :func:`run`, which replicates into a session."""

from __future__ import annotations

import signal
from collections.abc import Callable
from contextlib import contextmanager

import numpy as np

from .. import threads
from .._arrays import as_signal
from ..exceptions import DfidError, SessionError
from ..limits import DriveLimits, ResponseLimits, intersect
from ..metrics import Criterion
from ..replicate import ReplicationResult, replicate
from ..rig import Rig, StandIn
from .session.store import Session


class ReplayRig(StandIn):
    """Stands in for ``rig`` while a session's recorded runs are replayed.

    Returns the recorded responses for the first runs, checking that each drive asked for is
    the recorded one bit for bit, then plays on ``rig``.

    Parameters
    ----------
    rig : Rig
    session : Session
    """

    def __init__(self, rig: Rig, session: Session) -> None:
        self.rig = rig
        self.session = session
        self.played = 0
        self.last_retries: int | None = None  # a DAQ's re-acquisitions of the last run
        super().__init__(rig)

    @property
    def replaying(self) -> bool:
        """Whether the next run returns a recorded response (one that passed the
        measurement gate when it was measured: it is not checked, nor acquired, again)."""
        return self.played < len(self.session.runs)

    def run(self, drive: object) -> np.ndarray:
        """The recorded response while there is one, else the rig's.

        Parameters
        ----------
        drive : array_like, shape (samples, n_inputs)
        """
        i = self.played
        self.played += 1
        u = as_signal(drive, "drive", self.n_inputs)
        if i < len(self.session.runs):
            rec = self.session.load_run(i, error=False)
            if not np.array_equal(u, rec["drive"]):
                raise SessionError(
                    f"replaying run {i}, the method asked for another drive than the one "
                    "recorded: the method or its configuration changed, so the session cannot "
                    "be resumed exactly"
                )
            return rec["response"]
        if hasattr(self.rig, "acquisitions"):
            # Each run is one acquisition, and each the gate made again one more.
            again = sum((r.get("gate", {}).get("retries") or 0) for r in self.session.runs[:i])
            self.rig.acquisitions = self.session.manifest["acquisitions_before_runs"] + i + again
        y = self.rig.run(u)
        self.last_retries = getattr(self.rig, "last_retries", None)
        return y


@contextmanager
def stop_on_interrupt(notice: Callable[[], None] | None = None):
    """While active, the first Ctrl-C asks to stop after the current run (yields a list that
    becomes non-empty); a second one interrupts at once. A process that ignores SIGINT (a
    job a non-interactive shell started in the background) goes on ignoring it, as Python
    itself does.

    Parameters
    ----------
    notice : callable, optional
        Called on the first Ctrl-C, e.g. to say what it does.
    """
    requests: list[int] = []
    previous = signal.getsignal(signal.SIGINT)
    if previous is signal.SIG_IGN:
        yield requests
        return

    def handler(signum, frame):
        if requests:
            signal.signal(signal.SIGINT, previous)
            raise KeyboardInterrupt
        requests.append(signum)
        if notice is not None:
            notice()

    try:
        signal.signal(signal.SIGINT, handler)
    except ValueError:  # not the main thread: leave Ctrl-C alone
        yield requests
        return
    try:
        yield requests
    finally:
        signal.signal(signal.SIGINT, previous)


class _ScoringAlongside:
    """``method``, whose ``start`` builds the session's target metrics alongside itself:
    the first run's scores then wait for neither."""

    def __init__(self, method, prepare: Callable[[], object]) -> None:
        self._method = method
        self._prepare = prepare

    def __getattr__(self, name: str):
        return getattr(self._method, name)

    def start(self, *args: object, **kwargs: object) -> None:
        with threads.alongside(self._prepare) as prepared:
            self._method.start(*args, **kwargs)
        prepared.result()


def run(
    session: Session,
    rig: Rig,
    method,
    *,
    iterations: int,
    limits: DriveLimits | None = None,
    clip: bool | str = "updates",
    response_limits: ResponseLimits | None = None,
    stop: Criterion | None = None,
    on_run: Callable[[int, dict], None] | None = None,
    stop_requested: list | None = None,
    **options,
) -> ReplicationResult:
    """Replicate the session's target on ``rig``, recording every run; resumes where the
    session stopped. Holds the session's write lock (:meth:`Session.writing`) throughout.

    Parameters
    ----------
    session : Session
    rig : Rig
    method : Method
        A fresh method over the session's model, configured as when the session started.
    iterations : int
        Rig runs in total, the recorded ones included.
    limits : DriveLimits, optional
    clip : {"updates", True, False}
        See :func:`dfid.replicate`.
    response_limits : ResponseLimits, optional
        A recorded run that aborted stays rejected on replay, whatever these levels are
        now (raise them in ``[response_limits]`` to go on).
    stop : Criterion, optional
    on_run : callable, optional
        ``on_run(run, info)`` after each new run is recorded (progress display).
    stop_requested : list, optional
        Stop after the current run once this list is non-empty (see
        :func:`stop_on_interrupt`).
    **options
        Passed to :func:`dfid.replicate` (``tol_db``, ``slices``, ...).

    Returns
    -------
    ReplicationResult
    """
    ramp = options.pop("ramp", None)
    amended = session.manifest.get("amendments", [])
    with session.writing():
        # Everything from the manifest is read under the lock (writing() reads it afresh):
        # a run another process recorded meanwhile is replayed, never deleted or redone.
        if session.manifest.get("amendments", []) != amended:
            raise SessionError(
                f"{session.path} was amended by another process while this one waited "
                "(its [limits] or budget may have changed): run dfid resume again"
            )
        # The limits the session holds now are kept whatever the caller passed.
        limits = intersect(limits, *session.limits(), channels=rig.n_inputs)
        target = session.target()
        recorded = len(session.runs)
        replay = ReplayRig(rig, session)
        # The recorded runs replay at the levels they were played at; a changed ramp
        # applies to the runs to come.
        done = [float(r.get("level", 1.0)) for r in session.runs[1:]]
        schedule = [] if ramp is None else [float(v) for v in np.atleast_1d(ramp)]
        if done or schedule:
            options["ramp"] = done + schedule[len(done) :]

        def callback(run_index: int, info: dict) -> bool:
            if run_index >= recorded:
                if replay.last_retries is not None:
                    info = {**info, "retries": int(replay.last_retries)}
                session.record(run_index, info, target.data)
                if on_run is not None:
                    on_run(run_index, info)
            return bool(stop_requested)

        try:
            result = replicate(
                replay,
                target.data,
                _ScoringAlongside(method, lambda: session.scoring(target.data))
                if callable(getattr(method, "start", None))
                else method,
                iterations,
                limits=limits,
                clip=clip,
                response_limits=response_limits,
                drive=session.initial_drive(),
                reject=[r["run"] for r in session.runs if r.get("aborted")],
                stop=stop,
                callback=callback,
                **options,
            )
        except KeyboardInterrupt:
            session.fail("interrupted", status="stopped")
            raise
        except OSError as exc:
            # A full disk, a lost network share: what is recorded stays resumable ("stopped");
            # a rig's own error (DaqError) fails the campaign as any other.
            status = "failed" if isinstance(exc, DfidError) else "stopped"
            try:
                session.fail(f"{type(exc).__name__}: {exc}", status=status)
            except OSError:
                pass  # the manifest cannot be written either; it still lists every run
            raise
        except Exception as exc:
            session.fail(f"{type(exc).__name__}: {exc}")
            raise
        session.finish(result, stopped=result.status == 3)
    return result
