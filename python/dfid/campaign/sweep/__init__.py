"""Parameter studies: a grid of campaigns, each point a session, run on dask.distributed.

A sweep file holds a campaign (``[campaign]``, its tables nested exactly as ``dfid replicate``
takes them), a ``[grid]`` of dotted campaign keys to lists of values, whose product is the
sweep, and optionally ``[[cases]]``, a list of overrides that extend the product (or, with
``combine = "product"``, multiply it) and ``[sweep]`` options:

.. code-block:: toml

    [sweep]
    name = "methods"            # a label for the report
    tol_db = -50.0              # the study's tolerance: results count runs to reach it
    combine = "append"          # [[cases]] after the product; "product": every case × it

    [campaign.rig]
    bench = "linear"
    [campaign.target]
    lap = true
    [campaign.method]
    name = "newton"
    [campaign.run]
    iterations = 10

    [grid]
    "rig.bench" = ["linear", "mild_cubic"]
    "target.seed" = [0, 1, 2]

    [[cases]]                   # a case that changes the method (or the rig's or target's
    "method.name" = "pt"        # kind) starts that table afresh
    "run.iterations" = 30

Every point is checked against :mod:`dfid.campaign.spec` before anything runs. A point is named by
a hash of its whole campaign (``DIR/<id>/`` is its session), so running the same sweep again
finds its points: finished ones are taken as they are, unfinished ones resume from their
sessions. What a point produced is also kept as ``DIR/points/<id>.json`` (status, metrics,
NEE per run), from which ``DIR/results.csv`` (and ``results.parquet`` with pyarrow) and the
study report are made.

Points run as dask tasks (:func:`run_point`, one thread each, BLAS on one thread): on an
embedded ``LocalCluster`` by default, or on any dask cluster whose workers have dfid
installed and see ``DIR`` at the same path. A worker that dies mid-campaign has its point
rescheduled by dask; the point resumes from its session, whose lock and replay make sure
no run is lost or recorded twice.
"""

from __future__ import annotations

from .cluster import opened, run
from .grid import Point, Sweep, SweepError, load
from .point import ENDED, run_point, summarize
from .results import COLUMNS, results, write_results

__all__ = [
    "COLUMNS",
    "ENDED",
    "Point",
    "Sweep",
    "SweepError",
    "load",
    "opened",
    "results",
    "run",
    "run_point",
    "summarize",
    "write_results",
]
