"""The campaign wing: a TOML campaign played on a rig into a session folder that loses
nothing, and what is made of sessions afterwards. No library module imports it; the CLI
is its one client besides scripts.

Modules:

- :mod:`~dfid.campaign.spec`: the campaign file as typed tables (:mod:`~dfid.campaign.inputs`,
  :mod:`~dfid.campaign.controls`, in the words of :mod:`~dfid.campaign.keys`), checked
  before anything is built; ``docs/config.md`` is :mod:`~dfid.campaign.reference`'s;
- :mod:`~dfid.campaign.build`: the rig, target, model, method and limits a campaign names
  (the acoustic room's in :mod:`~dfid.campaign.room`);
- :mod:`~dfid.campaign.lifecycle`: start, go, resume and amend a campaign;
- :mod:`~dfid.campaign.replay`: replicate into a session (:func:`run`), replaying what it
  recorded;
- :mod:`~dfid.campaign.session`: the session folder;
- :mod:`~dfid.campaign.sweep`, :mod:`~dfid.campaign.study`: grids of campaigns and their
  study;
- :mod:`~dfid.campaign.report`, :mod:`~dfid.campaign.demo`: a session's report, and the
  demo.
"""

from __future__ import annotations

from .build import Built
from .dump import dumps
from .lifecycle import amend, go, resume_config, start
from .replay import ReplayRig, run, stop_on_interrupt
from .session import Session
from .spec import AMENDABLE, Campaign, ConfigError, load, parse

__all__ = [
    "AMENDABLE",
    "Built",
    "Campaign",
    "ConfigError",
    "ReplayRig",
    "Session",
    "amend",
    "dumps",
    "go",
    "load",
    "parse",
    "resume_config",
    "run",
    "start",
    "stop_on_interrupt",
]
