"""Every public function and method documents each of its parameters (numpydoc)."""

from __future__ import annotations

import dataclasses
import importlib
import inspect
import re

import pytest

import dfid

MODULES = [
    importlib.import_module(f"dfid.{name}")
    for name in (
        "acoustic",
        "alignment",
        "benches",
        "cli",
        "campaign",
        "campaign.build",
        "campaign.controls",
        "campaign.dump",
        "campaign.inputs",
        "campaign.keys",
        "campaign.lifecycle",
        "campaign.reference",
        "campaign.replay",
        "campaign.room",
        "campaign.target_file",
        "campaign.watch",
        "campaign.programme",
        "campaign.schedule",
        "campaign.play",
        "campaign.drive_file",
        "convolution",
        "edit",
        "edit.cut",
        "edit.fatigue",
        "edit.summary",
        "daq.analog_discovery",
        "campaign.demo",
        "daq.layout",
        "daq.room",
        "daq.sound_device",
        "ident",
        "inverse",
        "models",
        "io",
        "killable",
        "latency",
        "limits",
        "metrics",
        "operator",
        "page",
        "plants",
        "plot",
        "progress",
        "reach",
        "scaling",
        "outcome",
        "replicate",
        "campaign.report",
        "rig",
        "campaign.spec",
        "campaign.session",
        "seven_post",
        "signals",
        "campaign.study",
        "campaign.sweep",
        "threads",
        "methods.base",
        "methods.ilc",
        "methods.newton",
        "methods.anderson",
        "methods.cg",
        "methods.planning",
        "methods.pulse_train",
        "methods.line_steps",
        "methods.estimation",
    )
]


def _public_callables():
    for module in MODULES:
        for name in getattr(module, "__all__", []):
            obj = getattr(module, name)
            if inspect.isfunction(obj):
                yield f"{module.__name__}.{name}", obj
            elif inspect.isclass(obj) and (obj.__module__ + ".").startswith(module.__name__ + "."):
                # defined in the module, or in a module of its package
                yield f"{module.__name__}.{name}", obj
                for attr, member in vars(obj).items():
                    if attr.startswith("_"):
                        continue
                    func = (
                        member.__func__
                        if isinstance(member, (classmethod, staticmethod))
                        else member
                    )
                    if inspect.isfunction(func):
                        yield f"{module.__name__}.{name}.{attr}", func


def _documented(doc: str) -> set[str]:
    names = set()
    for line in doc.splitlines():
        m = re.match(r"^\s{0,8}(\*{0,2}[A-Za-z_][\w, ]*?)\s*:\s", line)
        if m:
            for part in m.group(1).split(","):
                names.add(part.strip().lstrip("*"))
    return names


CASES = list(_public_callables())


@pytest.mark.parametrize("name,obj", CASES, ids=[c[0] for c in CASES])
def test_parameters_are_documented(name, obj):
    doc = inspect.getdoc(obj)
    assert doc, f"{name} has no docstring"
    if inspect.isclass(obj):
        if obj.__init__ is object.__init__:
            return
        target = obj.__init__
    else:
        target = obj
    params = [
        name
        for name, p in inspect.signature(target).parameters.items()
        if name not in ("self", "cls")
        and not name.startswith("_")
        and p.kind not in (p.VAR_POSITIONAL, p.VAR_KEYWORD)
    ]
    # A campaign table's fields document themselves: each declares its key's doc, which
    # docs/config.md shows (dfid.campaign.keys).
    declared = {
        f.name
        for f in (dataclasses.fields(obj) if dataclasses.is_dataclass(obj) else ())
        if "key" in f.metadata and f.metadata["key"].doc
    }
    missing = [p for p in params if p not in _documented(doc) | declared]
    assert not missing, f"{name} does not document {missing}"


def test_the_package_exports_what_it_documents():
    for name in dfid.__all__:
        assert hasattr(dfid, name)
