"""DFID update laws: each turns a played drive and its measured error into the next drive.

All follow :class:`Method`; :func:`dfid.replicate` runs any of them against any rig.
:data:`METHODS` names the ones a campaign configuration can choose, and :func:`build` makes
one over an identified model.
"""

from __future__ import annotations

import inspect
import re
from dataclasses import dataclass

from ..exceptions import ParameterError
from ..inverse import lstsq_inverse
from ..models import FirModel
from .base import Method
from .estimation import EBPTFxLMS
from .ilc import FreqILC, TimeILC
from .newton import NewtonILC
from .pulse_train import PTFxLMS, online_pass

__all__ = [
    "METHODS",
    "EBPTFxLMS",
    "FreqILC",
    "Method",
    "NewtonILC",
    "Option",
    "PTFxLMS",
    "TimeILC",
    "build",
    "online_pass",
    "options",
]

#: The methods a campaign names, by their configuration key.
METHODS: dict[str, type] = {
    "newton": NewtonILC,
    "pt": PTFxLMS,
    "eb": EBPTFxLMS,
    "time_ilc": TimeILC,
    "freq_ilc": FreqILC,
}

# TimeILC runs on a delayed inverse that build() designs from the model with these.
_INVERSE_OPTIONS = {
    "taps": ("int", "3 × the model's taps", "Length of the least-squares delayed inverse."),
    "delay": ("int", "the model's taps", "Its modelling delay Δ in samples."),
}
_MODEL_ARGUMENTS = {"self", "model", "frf", "inverse", "delay"}


@dataclass(frozen=True)
class Option:
    """One keyword option of a method, as its signature and docstring give it.

    Attributes
    ----------
    name : str
    types : tuple of str
        What a configuration may give: among ``"int"``, ``"float"``, ``"bool"``, ``"str"``,
        ``"list"`` (an array or a tuple).
    default : object
        The default, or the words for a computed one.
    doc : str
        The docstring's description.
    """

    name: str
    types: tuple[str, ...]
    default: object
    doc: str


def _types(annotation: str) -> tuple[str, ...]:
    out: list[str] = []
    for part in (p.strip() for p in annotation.split("|")):
        if part in ("int", "bool", "str"):
            out.append(part)
        elif part == "float":
            out += ["float", "int"]
        elif part.startswith(("np.ndarray", "tuple", "list")):
            out.append("list")
    return tuple(dict.fromkeys(out))


def _descriptions(doc: str) -> dict[str, str]:
    """Each parameter's description from a numpydoc ``Parameters`` section."""
    section = doc.split("Parameters\n", 1)[-1].split("\n\n    Attributes", 1)[0]
    found: dict[str, str] = {}
    names: list[str] = []
    for line in section.splitlines()[1:]:
        if re.match(r"^    \S", line):
            names = [n.strip() for n in line.split(":")[0].split(",")]
            for n in names:
                found[n] = ""
        elif line.startswith("        ") and names:
            for n in names:
                found[n] = (found[n] + " " + line.strip()).strip()
    return found


def options(name: str) -> dict[str, Option]:
    """The options of method ``name`` (a key of :data:`METHODS`), from its signature.

    Parameters
    ----------
    name : str
    """
    cls = METHODS[name]
    init = vars(cls)["__init__"]
    docs = _descriptions("    " + (cls.__doc__ or "").strip())
    out: dict[str, Option] = {}
    if cls is TimeILC:
        for key, (kind, words, doc) in _INVERSE_OPTIONS.items():
            out[key] = Option(key, (kind,), words, doc)
    for p in inspect.signature(init).parameters.values():
        if p.name in _MODEL_ARGUMENTS:
            continue
        default: object = None if p.default is inspect.Parameter.empty else p.default
        out[p.name] = Option(p.name, _types(str(p.annotation)), default, docs.get(p.name, ""))
    return out


def build(name: str, model: FirModel, **opts: object) -> Method:
    """Method ``name`` over ``model`` with its options.

    Parameters
    ----------
    name : str
        A key of :data:`METHODS`.
    model : FirModel
        The identified plant.
    **opts
        The method's options (see :func:`options`); ``time_ilc`` also takes ``taps`` and
        ``delay`` of its delayed inverse.

    Raises
    ------
    ParameterError
        An unknown method or option, or an option out of range.
    """
    if name not in METHODS:
        raise ParameterError(f"unknown method {name!r}; choose from {sorted(METHODS)}")
    unknown = set(opts) - set(options(name))
    if unknown:
        raise ParameterError(f"{name} has no option {sorted(unknown)[0]!r}")
    if name == "time_ilc":
        taps = int(opts.pop("taps", 3 * model.n_taps))  # type: ignore[call-overload]
        delay = int(opts.pop("delay", model.n_taps))  # type: ignore[call-overload]
        return TimeILC(lstsq_inverse(model, taps, delay), delay, **opts)  # type: ignore[arg-type]
    return METHODS[name](model, **opts)
