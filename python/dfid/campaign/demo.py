"""The README's main job: the shipped campaign ``dfid/data/demo.toml`` (identify a thesis
bench, replicate its service target with Newton ILC) and, for comparison, the same campaign
with the thesis's PT-Fx-LMS, through the same configuration → session → report path as
``dfid replicate``. The output folder is a session that ``dfid report``, ``dfid resume`` and
``dfid export`` accept; the comparison is a session inside it.
"""

from __future__ import annotations

import copy
import tomllib
from collections.abc import Callable, Sequence
from importlib import resources
from pathlib import Path

from ..exceptions import ParameterError
from . import lifecycle, report
from .dump import dumps
from .session import Session
from .spec import parse

__all__ = ["COMPARISON", "DEMO_MARK", "config_text", "run"]

#: The first line of the demo's configuration: the sign that a folder holds a demo session
#: the next demo may replace.
DEMO_MARK = "# dfid demo"
#: Where, inside the demo session, the comparison campaign's session goes.
COMPARISON = "compare-pt"
_LABELS = {"newton": "Newton ILC", "pt": "PT-Fx-LMS"}


def config_text() -> str:
    """The shipped demo campaign (TOML)."""
    return resources.files("dfid").joinpath("data/demo.toml").read_text()


def run(
    bench: str = "mild_cubic",
    out: str | Path = "dfid-report",
    *,
    taps: int | None = None,
    passes: int | None = None,
    seed: int | None = None,
    newton_runs: int = 10,
    pt_runs: int = 30,
    methods: Sequence[str] = ("newton", "pt"),
    progress: bool | None = None,
    say: Callable[[str], None] | None = None,
) -> list[Path]:
    """Run the demo campaign into ``out`` and write its report in ``out/report``.

    A previous demo session in ``out`` is replaced; any other session there is refused.

    Parameters
    ----------
    bench : str
        A bench with a service target (``dfid.benches.BENCHES``).
    out : path
        The session folder.
    taps, passes, seed : int, optional
        FIR length, LMS passes, and the seed of the identification drive and the target
        (default: the shipped campaign's).
    newton_runs, pt_runs : int
        Rig runs after the first (zero-drive) one for each method.
    methods : sequence of {"newton", "pt"}
        The first is the session's method, the second (if any) its comparison.
    progress : bool, optional
        Progress bars (default: on a terminal).
    say : callable, optional
        ``say(text)`` as each stage starts.

    Returns
    -------
    list of Path
        The report's files, ``summary.md`` first.
    """
    methods = tuple(methods)
    if not methods or set(methods) - set(_LABELS) or len(set(methods)) != len(methods):
        raise ParameterError(f"methods must be 'newton', 'pt' or both, got {methods}")
    for name, value in (("newton_runs", newton_runs), ("pt_runs", pt_runs)):
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise ParameterError(f"{name} must be at least 1, got {value!r}")
    say = say or (lambda _text: None)
    out = Path(out)
    runs = {"newton": newton_runs, "pt": pt_runs}
    raw = tomllib.loads(config_text())
    raw["rig"]["bench"] = bench
    for key, given in (("taps", taps), ("passes", passes), ("seed", seed)):
        if given is not None:
            raw["model"][key] = given
    if seed is not None:
        raw["target"]["seed"] = seed
    raw["run"]["iterations"] = runs[methods[0]] + 1
    if methods[0] == "pt":
        raw["method"] = {"name": "pt"}
        raw["run"].pop("tol_db")
    config = parse(raw, "demo.toml", out.resolve().parent)
    text = f"{DEMO_MARK}: dfid/data/demo.toml with the demo's flags\n\n{dumps(raw)}"
    _replace_previous_demo(out)
    say(f"identifying the {bench} bench and recording its service target")
    session, built = lifecycle.start(config, out, text, progress=progress)
    say(f"replicating with {_LABELS[methods[0]]}")
    result = lifecycle.go(session, config, built=built, progress=progress)
    say(result.message)
    for other in methods[1:]:
        say(f"replicating with {_LABELS[other]}, for comparison, on the same model")
        raw2 = copy.deepcopy(raw)
        raw2["model"] = {"file": str((out / "model.npz").resolve())}
        raw2["method"] = {"name": other}
        raw2["run"] = {"iterations": runs[other] + 1}
        compare = parse(raw2, "demo.toml", out.resolve())
        folder = out / f"compare-{other}"
        sub, sub_built = lifecycle.start(compare, folder, None)
        lifecycle.go(sub, compare, built=sub_built, progress=progress)
        session.add_comparison(_LABELS[other], folder.name)
    say("writing the report")
    return report.write(Session.open(out), out / "report")


def _replace_previous_demo(out: Path) -> None:
    marker = out / "config.toml"
    if not (out / "manifest.json").exists():
        return
    if not (marker.is_file() and marker.read_text().startswith(DEMO_MARK)):
        raise ParameterError(
            f"{out} holds a session that is not a demo's; choose another --out folder"
        )
    for folder in sorted(out.glob("compare-*")):
        if (folder / "manifest.json").exists():
            Session.discard(folder, recorded_runs=True)
    Session.discard(out, recorded_runs=True)
