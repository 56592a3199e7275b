"""Campaigns: a configuration played into a session folder. The one path that
``dfid replicate``, ``dfid resume`` and ``dfid demo`` share; the CLI only parses arguments
and prints.

A campaign never leaves a folder stuck: everything that can be checked is checked before the
session exists (:mod:`dfid.campaign.spec`, then the method against the identified model); a
session with no recorded run is replaced by the next :func:`start` in its folder; a campaign that
fails is marked *failed* with its reason, and ``dfid resume`` goes on from its last run.
"""

from __future__ import annotations

import datetime
import os
import sys
import warnings
from collections.abc import Callable
from pathlib import Path

from ..progress import ProgressBar
from ..replicate import ConvergenceWarning, ReplicationResult
from . import build, replay
from .build import Built
from .session import Session
from .spec import AMENDABLE, Campaign, ConfigError, migrate, parse

__all__ = ["amend", "go", "resume_config", "start"]


def start(
    config: Campaign,
    folder: str | os.PathLike,
    config_text: str | None = None,
    *,
    progress: bool | None = False,
    say: Callable[[str], None] | None = None,
) -> tuple[Session, Built]:
    """Build what ``config`` describes and create its session in ``folder``.

    The rig is made, the target read or recorded, the model read or identified, and the
    method built over it, all before the session is created, so a mistake found on the way
    leaves nothing behind. A session in ``folder`` that has no recorded run (a campaign
    that failed before its first run, or was killed during identification) is replaced.

    Parameters
    ----------
    config : Campaign
    folder : path
    config_text : str, optional
        The configuration file as written, kept as ``config.toml``.
    progress : bool, optional
        Progress bars during identification (None: on a terminal).
    say : callable, optional
        ``say(text)`` for what is happening.

    Returns
    -------
    session : Session
    built : Built
        The rig, the method and the drive limits, ready for :func:`go`.

    Raises
    ------
    SessionError
        ``folder`` holds a session with recorded runs (resume it), or one in use.
    """
    folder = Path(folder)
    if Session.discard(folder) and say is not None:
        say(f"replacing the session in {folder}, which has no recorded run")
    rig = build.rig(config)
    # A [limits] or [response_limits] list of the wrong length, before the rig plays.
    limits = build.limits(config, rig)
    build.response_limits(config, rig)
    target = build.target(config, rig)
    initial = build.initial_drive(config, rig, target.history)  # before the rig plays
    identified = build.model(config, rig, progress=progress is not False)
    if identified.record is not None:
        _check_coverage(identified.record[0], target.history, rig.fs)
    method = build.method(config, identified.model)
    session = Session.create(
        folder,
        rig=rig,
        target=target.history,
        model=identified.model,
        config=config.raw,
        config_text=config_text,
        config_dir=config.base,
        acquisitions=getattr(rig, "acquisitions", 0),
        identification=identified.record,
        target_drive=target.drive,
        compared=identified.compared,
        initial_drive=initial,
    )
    return session, Built(rig, method, limits)


def _check_coverage(drive, target, fs: float) -> None:
    """Warn when the target asks for frequencies the identification never excited."""
    from ..ident import UncoveredTargetWarning, uncovered

    fraction, band = uncovered(drive, target.data, fs)
    if fraction > 0.01:
        where = f" ({band[0]:.3g}-{band[1]:.3g} Hz)" if band else ""
        warnings.warn(
            f"{100 * fraction:.1f} % of the target's energy lies where the identification "
            f"drive had none{where}: the model is a guess there. Widen the drive's band "
            "([model] drive or seconds), or prepare the target's band ([target.prepare])",
            UncoveredTargetWarning,
            stacklevel=3,
        )


def go(
    session: Session,
    config: Campaign,
    *,
    built: Built | None = None,
    iterations: int | None = None,
    progress: bool | None = None,
    verbose: bool = False,
    stop_requested: list | None = None,
) -> ReplicationResult:
    """Replicate the session's target as ``config`` says, from where the session stands.

    Parameters
    ----------
    session : Session
    config : Campaign
    built : Built, optional
        What :func:`start` built (default: built now from ``config``, over the session's
        model).
    iterations : int, optional
        Rig runs in total (default ``[run] iterations``).
    progress : bool, optional
        A progress bar over the runs with the worst NEE (default: on a terminal).
    verbose : bool
        Without a bar, a line per run on stderr.
    stop_requested : list, optional
        Stop after the current run once non-empty
        (:func:`dfid.campaign.stop_on_interrupt`).

    Returns
    -------
    ReplicationResult

    Raises
    ------
    Exception
        Whatever stopped the campaign; a failure during the runs marks the session
        *failed* with the reason (:func:`dfid.campaign.run`).
    """
    model = session.model()
    built = build.built(config, model) if built is None else built
    rig = build.aligned(config, built.rig, model)
    budget = config.run.iterations if iterations is None else iterations
    bar = ProgressBar(budget, "runs", enabled=progress)
    relaxed = [0]

    def on_run(run: int, info: dict) -> None:
        relaxed[0] += not info["accepted"]
        worst = max(float(v) for v in info["nee_db"])
        note = f", {relaxed[0]} rejected" if relaxed[0] else ""
        clipped = ", clipped" if info.get("clipped") else ""
        # The count of runs made beside the number of the last (runs number from 0).
        bar.update(run + 1, f"run {run}: NEE {worst:7.2f} dB{note}{clipped}")
        if verbose and not bar.enabled:
            flag = "" if info["accepted"] else " (rejected)"
            print(f"dfid: run {run:4d}  NEE {worst:8.2f} dB{flag}{clipped}", file=sys.stderr)

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)  # the result's message says it
        try:
            return replay.run(
                session,
                rig,
                built.method,
                iterations=budget,
                limits=built.limits,
                clip=config.limits.clip,
                response_limits=build.response_limits(config),
                gate=build.gate(config),
                stop=build.criterion(config),
                on_run=on_run,
                stop_requested=stop_requested,
                **build.run_options(config),
            )
        finally:
            bar.close()


def resume_config(session: Session) -> Campaign:
    """The configuration ``session`` was started (or last amended) with.

    Parameters
    ----------
    session : Session

    Raises
    ------
    SessionError
        The session was not started from a configuration.
    """
    from ..exceptions import SessionError

    raw = session.manifest["config"]
    if not raw:
        raise SessionError(f"{session.path} was not started from a configuration")
    base = Path(session.manifest["config_dir"] or session.path)
    return parse(migrate(raw), session.path / "config.toml", base)


def amend(session: Session, config: Campaign, text: str) -> list[str]:
    """Let ``config`` replace the session's configuration for the runs still to come.

    Only :data:`AMENDABLE` tables may differ: the rig, the target, the model and the method
    are what the recorded runs were made with. The change is recorded in the manifest
    (``amendments``: when, at which run, the tables before and after) and the new file is
    kept as ``config.toml``.

    Parameters
    ----------
    session : Session
    config : Campaign
        The new configuration (already checked against the schema).
    text : str
        Its file's text.

    Returns
    -------
    list of str
        The tables that changed.

    Raises
    ------
    ConfigError
        A table outside :data:`AMENDABLE` differs.
    """
    old = resume_config(session).raw
    new = config.raw
    for table in sorted(set(old) | set(new)):
        if table not in AMENDABLE and old.get(table, {}) != new.get(table, {}):
            raise ConfigError(
                config.source,
                table,
                "",
                f"differs from the session's; resuming may change only "
                f"{', '.join(f'[{t}]' for t in AMENDABLE)} (start a new session for the rest)",
            )
    if old.get("run", {}).get("drive") != new.get("run", {}).get("drive"):
        raise ConfigError(
            config.source,
            "run",
            "drive",
            "differs from the session's: run 0 played the session's initial drive "
            "(start a new session to start from another)",
        )
    changed = [t for t in AMENDABLE if old.get(t, {}) != new.get(t, {})]
    if changed:
        session.amend(
            {
                "time": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
                "at_run": len(session.runs),
                "before": {t: old.get(t, {}) for t in changed},
                "after": {t: new.get(t, {}) for t in changed},
            },
            new,
            text,
            config.base,
        )
    return changed
