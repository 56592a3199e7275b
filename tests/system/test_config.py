"""The campaign schema: every mistake of a first day is one line naming the key, exit 2,
before the rig moves; the docs are generated from the schema."""

from __future__ import annotations

import dataclasses
import importlib
from pathlib import Path

import numpy as np
import pytest

from dfid import benches, cli, ident, methods
from dfid.campaign import build, reference
from dfid.campaign import spec as schema
from dfid.campaign.keys import type_error

GOOD = """
[rig]
bench = "linear"

[target]
service = true

[model]
taps = 200
seconds = 6.0

[method]
name = "pt"
safety = 0.5

[limits]
min = -30000.0
max = 10000.0

[run]
iterations = 3

[stop]
nee_db = -80.0
"""

# (what to change in GOOD, the table and key the message names, a fragment of it)
MISTAKES = [
    ("iterations = 3", "iterations = -2", "[run] iterations", "at least 1"),
    ("iterations = 3", 'iterations = "ten"', "[run] iterations", "whole number"),
    ("iterations = 3", "iteration = 3", "[run] iteration", "did you mean 'iterations'"),
    ("max = 10000.0", "mx = 10000.0", "[limits] mx", "did you mean 'max'"),
    ("nee_db = -80.0", "nee = -80.0", "[stop] nee", "did you mean 'nee_db'"),
    ("safety = 0.5", "saftey = 0.5", "[method] saftey", "did you mean 'safety'"),
    ("safety = 0.5", "safety = 2.0", "[method] safety", "(0, 1]"),
    ("safety = 0.5", 'safety = "high"', "[method] safety", "float"),
    ("min = -30000.0", "min = 20000.0", "[limits] min", "not below max"),
    ("min = -30000.0", "min = 5000.0", "[limits] min", "the first run plays zeros"),
    ("taps = 200", "tap = 200", "[model] tap", "did you mean 'taps'"),
    ("taps = 200", "taps = 0", "[model] taps", "at least 1"),
    ('bench = "linear"', 'bench = "linear"\nsnr = 10.0', "[rig] snr", "did you mean 'snr_db'"),
    ("service = true", "service = true\nsed = 1", "[target] sed", "did you mean 'seed'"),
    ("[run]", "[run]\ntol_db = 50.0", "[run] tol_db", "negative"),
    ("[run]", "[runs]", "[runs]", "did you mean 'run'"),
    ('name = "pt"', 'name = "newtn"', "[method] name", "did you mean 'newton'"),
    ('bench = "linear"', 'bench = "linear"\nacoustic = "SISO"', "[rig]", "exactly one"),
    ("service = true", 'service = true\nfile = "t.rsp"', "[target]", "exactly one"),
    ('bench = "linear"', 'bench = "random_mimo"', "[rig] options", "random_mimo needs"),
    ('bench = "linear"', 'bench = "quarter_car"', "[target] service", "use lap = true"),
    ("seconds = 6.0", "seconds = 6.0\npasses = 3", "[model] passes", "when 'lms' identifies"),
    ("[stop]", "[stop]\nband = [50.0, 5.0]", "[stop] band", "increasing"),
    ("[run]", "[run]\nslices = [[2.0]]", "[run] slices", "[start, end]"),
]


def _write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


@pytest.mark.parametrize("old,new,where,fragment", MISTAKES, ids=[m[1] for m in MISTAKES])
def test_a_mistake_is_one_line_naming_the_key_before_the_rig_moves(
    tmp_path, capsys, old, new, where, fragment
):
    assert old in GOOD
    bad = _write(tmp_path / "camp.toml", GOOD.replace(old, new, 1))
    assert cli.main(["replicate", str(bad), "-q"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1, err
    assert f"{bad}: {where}" in err and fragment in err
    # Nothing was made, so the corrected campaign runs in the same folder.
    assert not (tmp_path / "camp-session").exists()
    _write(bad, GOOD)
    assert cli.main(["replicate", str(bad), "-q"]) == 0
    capsys.readouterr()


def test_a_folder_or_a_missing_file_as_the_config(tmp_path, capsys):
    assert cli.main(["replicate", str(tmp_path)]) == 2
    assert "is a folder" in capsys.readouterr().err
    assert cli.main(["replicate", str(tmp_path / "none.toml")]) == 2
    assert "no such file" in capsys.readouterr().err
    (tmp_path / "bin.toml").write_bytes(b"\xff\xfe\x00")
    assert cli.main(["replicate", str(tmp_path / "bin.toml")]) == 2
    assert "bin.toml" in capsys.readouterr().err


def test_the_schema_accepts_every_shipped_example():
    root = Path(__file__).resolve().parents[2]
    shipped = [*root.glob("examples/*.toml"), *root.glob("python/dfid/data/*.toml")]
    assert shipped
    for path in shipped:
        schema.load(path)


def test_the_toml_in_the_docs_follows_the_schema(tmp_path):
    import re
    import tomllib

    from dfid.campaign import sweep

    root = Path(__file__).resolve().parents[2]
    blocks = [
        block
        for doc in [root / "README.md", *root.glob("docs/*.md")]
        for block in re.findall(r"```toml\n(.*?)```", doc.read_text(), re.S)
    ]
    assert blocks
    for block in blocks:
        raw = tomllib.loads(block)
        if "events" in raw:  # a programme: every event's campaign is checked
            import numpy as np

            from dfid import io
            from dfid.campaign import programme

            for event in raw["events"].values():  # an event's drive is read with its target
                if "drive" in event:
                    record = io.TimeHistory(np.zeros((1000, 1)), 1000.0)
                    for name in (event["target"], event["drive"]):
                        io.write(tmp_path / name, record)
            (tmp_path / "programme.toml").write_text(block)
            assert programme.load(tmp_path / "programme.toml").passes()
        elif "campaign" in raw:  # a sweep: every point is checked
            (tmp_path / "sweep.toml").write_text(block)
            assert sweep.load(tmp_path / "sweep.toml").points
        else:
            schema.parse(raw, "docs")


@pytest.mark.slow
def test_the_guides_campaign_runs_as_written(tmp_path, capsys):
    """A new user's first copy: the guide's campaign file, pasted as it is, runs (it named
    a target file that is not shipped, and limits its identification drive broke)."""
    import re

    guide = (Path(__file__).resolve().parents[2] / "docs" / "guide.md").read_text()
    path = _write(tmp_path / "campaign.toml", re.findall(r"```toml\n(.*?)```", guide, re.S)[0])
    assert cli.main(["replicate", str(path), "--iterations", "2", "-q"]) == 0, capsys.readouterr()


def test_docs_config_md_is_generated_from_the_schema():
    doc = Path(__file__).resolve().parents[2] / "docs" / "config.md"
    assert doc.read_text() == reference.markdown() + "\n", "run: python tools/config_doc.py"


def test_every_method_option_is_documented_and_typed():
    for name in methods.METHODS:
        for key, option in methods.options(name).items():
            assert option.doc, f"{name}.{key} has no description"
            assert option.types, f"{name}.{key} has no type"
    assert set(methods.options("time_ilc")) == {"taps", "delay", "gain"}


def test_every_schema_key_is_documented_and_checked_for_type():
    for table, keys in schema.SCHEMA.items():
        for key, spec in keys.items():
            assert spec.doc, f"[{table}] {key}"
            wrong = 3 if spec.kind in ("str", "switch") else "text"
            assert type_error(spec.kind, wrong) is not None, f"[{table}] {key}"


def test_a_random_mimo_bench_with_a_target_file_runs_from_the_cli(tmp_path):
    import numpy as np

    from dfid import benches, io
    from dfid.campaign import Session

    rig = benches.random_mimo(3, 2, 6, seed=4)
    drive = np.random.default_rng(1).standard_normal((3000, 2)) * 0.5
    io.write(tmp_path / "t.npz", io.TimeHistory(rig.run(drive), rig.fs))
    path = _write(
        tmp_path / "mimo.toml",
        '[rig]\nbench = "random_mimo"\n[rig.options]\nn_outputs = 3\nn_inputs = 2\norder = 6\n'
        'seed = 4\n[target]\nfile = "t.npz"\n[model]\ntaps = 64\nseconds = 5.0\n'
        "[run]\niterations = 3\n",
    )
    assert cli.main(["replicate", str(path), "-q"]) == 0
    runs = Session.open(tmp_path / "mimo-session").runs
    assert max(runs[-1]["metrics"]["nee_db"]) < -40


PREPARED = """
[rig]
bench = "linear"
[target]
file = "road.npz"
[target.prepare]
detrend = "linear"
band = [1.0, 100.0]
taper = 0.5
[model]
taps = 200
seconds = 6.0
[run]
iterations = 3
"""


def test_a_target_file_is_prepared_before_the_campaign(tmp_path, capsys):
    import numpy as np

    from dfid import benches, io
    from dfid.campaign import Session

    rig = benches.linear()
    truth = benches.service_target(rig)[:8000]
    # Recorded at 1024 Hz with an offset and a drift: prepare resamples and detrends it.
    t = np.arange(int(truth.shape[0] * 1.024)) / 1024.0
    recorded = np.interp(t, np.arange(truth.shape[0]) / 1000.0, truth[:, 0]) + 0.01 + 0.002 * t
    io.write(tmp_path / "road.npz", io.TimeHistory(recorded[:, None], 1024.0))
    path = _write(tmp_path / "prep.toml", PREPARED)
    assert cli.main(["replicate", str(path), "-q"]) == 0
    target = Session.open(tmp_path / "prep-session").target()
    assert target.fs == 1000.0 and abs(target.data.mean()) < 5e-3 * np.abs(target.data).max()
    assert target.data[0, 0] == 0.0  # tapered
    recorded[5000] += 10 * np.abs(recorded).max()
    io.write(tmp_path / "road.npz", io.TimeHistory(recorded[:, None], 1024.0))
    other = _write(tmp_path / "spiky.toml", PREPARED)
    assert cli.main(["replicate", str(other), "-q"]) == 2
    err = capsys.readouterr().err
    assert "[target] file: ch1: a spike: sample 5000" in err
    assert not (tmp_path / "spiky-session").exists()


def test_prepare_keys_are_checked():
    base = GOOD.replace("service = true", 'file = "x.npz"\n[target.prepare]\ndetrend = "cubic"')
    with pytest.raises(schema.ConfigError, match=r"\[target.prepare\] detrend: 'cubic'"):
        schema.parse(__import__("tomllib").loads(base), "c.toml")
    with pytest.raises(schema.ConfigError, match=r"\[target\] prepare: applies only to a target"):
        schema.parse(
            __import__("tomllib").loads(
                GOOD.replace("service = true", "service = true\n[target.prepare]\ntaper = 1.0")
            ),
            "c.toml",
        )


def test_a_noise_floor_before_identification_warns_on_a_weak_drive(tmp_path, capsys):
    text = (
        '[rig]\nfactory = "weakrig:make"\n[target]\nfile = "t.npz"\n'
        '[model]\ndrive = "d.npz"\ntaps = 64\nnoise_floor = 2.0\n[run]\niterations = 2\n'
    )
    (tmp_path / "weakrig.py").write_text(
        "import dfid\nfrom dfid import benches\n\n"
        "def make():\n"
        "    return dfid.SimulatedRig(benches.linear().plant, noise_rms=1e-4, seed=3)\n"
    )

    from dfid import benches, io

    rig = benches.linear()
    drive = benches.spring_identification_drive(5.0) * 1e-3  # a far too gentle drive
    io.write(tmp_path / "d.npz", io.TimeHistory(drive, rig.fs))
    io.write(tmp_path / "t.npz", io.TimeHistory(rig.run(drive[:2000] * 100), rig.fs))
    path = _write(tmp_path / "weak.toml", text)
    assert cli.main(["replicate", str(path), "-q"]) == 0
    err = capsys.readouterr().err
    assert "dfid: warning: the identification drive stands less than 30 dB above the" in err
    assert "noise floor on y0 (" in err


def test_an_auto_ridge_is_chosen_from_the_identification_record(tmp_path):
    for name, text in (
        ("auto.toml", GOOD.replace("seconds = 6.0", 'seconds = 6.0\nridge = "auto"')),
        ("default.toml", GOOD),  # the default
    ):
        c = schema.load(_write(tmp_path / name, text))
        rig = build.rig(c)
        identified = build.model(c, rig)
        model, (drive, response) = identified.model, identified.record
        ridge, chosen = ident.select_ridge(drive, response, 200, fs=rig.fs)
        assert np.array_equal(model.taps, chosen.taps)
    fixed = schema.load(
        _write(
            tmp_path / "fixed.toml", GOOD.replace("seconds = 6.0", "seconds = 6.0\nridge = 1e-3")
        )
    )
    rig = build.rig(fixed)
    identified = build.model(fixed, rig)
    model, (drive, response) = identified.model, identified.record
    literal = ident.lstsq(drive, response, 200, fs=rig.fs, ridge=1e-3)
    assert np.array_equal(model.taps, literal.taps) and ridge != 1e-3
    with pytest.raises(
        schema.ConfigError, match=r'\[model\] ridge: must be a number ≥ 0 or "auto"'
    ):
        schema.load(
            _write(
                tmp_path / "bad.toml",
                GOOD.replace("seconds = 6.0", 'seconds = 6.0\nridge = "best"'),
            )
        )


def test_a_noisy_bench_without_a_seed_measures_the_documented_seed_0s_noise(tmp_path):
    """``[rig] seed`` is documented as 0: two rigs built from the same TOML measure the same
    noise (a resumed campaign replays the noise it measured)."""
    text = '[rig]\nbench = "linear"\nsnr_db = 30.0\n[target]\nservice = true\n'
    path = _write(tmp_path / "noisy.toml", text)
    drive = np.random.default_rng(3).standard_normal((2000, 1))
    first, second = (build.rig(schema.load(path)).run(drive) for _ in range(2))
    np.testing.assert_array_equal(first, second)
    seeded = _write(tmp_path / "seeded.toml", text.replace("snr_db", "seed = 0\nsnr_db"))
    np.testing.assert_array_equal(build.rig(schema.load(seeded)).run(drive), first)


def test_a_model_file_at_another_rate_is_refused_before_the_session_exists(tmp_path):
    from dfid import benches

    rig = benches.linear()
    np.savez(tmp_path / "m.npz", taps=np.ones((1, 1, 8)), fs=2 * rig.fs)
    path = _write(
        tmp_path / "m.toml",
        '[rig]\nbench = "linear"\n[target]\nservice = true\n[model]\nfile = "m.npz"\n',
    )
    assert cli.main(["replicate", str(path), "-q"]) == 2
    assert not (tmp_path / "m-session").exists()


def _quarter_target(tmp_path, names, units):
    from dfid import benches, io

    rig = benches.quarter_car()
    data = benches.lap_target(rig, 2)[:8000]
    order = [rig.output_names.index(n) if n in rig.output_names else i for i, n in enumerate(names)]
    io.write(tmp_path / "t.npz", io.TimeHistory(data[:, order], rig.fs, names, units))
    path = _write(
        tmp_path / "q.toml",
        '[rig]\nbench = "quarter_car"\n[target]\nfile = "t.npz"\n',
    )
    return schema.load(path), rig, data


def test_target_columns_are_matched_to_the_rigs_outputs_by_name(tmp_path):
    cfg, rig, data = _quarter_target(tmp_path, ["x_s''", "x_s", "x_s - x_u"], ["m/s^2", "m", "m"])
    got = build.target(cfg, rig).history
    assert got.names == rig.output_names
    np.testing.assert_array_equal(got.data, data)


@pytest.mark.parametrize(
    "names,units,fragment",
    [
        (["a", "b", "c"], ["m", "m", "m/s^2"], "are not the rig's outputs"),
        (["x_s", "x_s - x_u", "x_s''"], ["m", "m", "g"], "is in 'g' but"),
        (["ch1", "ch2", "ch3"], ["m", "mm", "m/s^2"], "is in 'mm' but"),
    ],
)
def test_target_columns_of_other_names_or_units_are_refused(tmp_path, names, units, fragment):
    cfg, rig, _ = _quarter_target(tmp_path, names, units)
    with pytest.raises(schema.ConfigError, match=fragment):
        build.target(cfg, rig)


def test_a_rig_with_default_names_takes_a_named_target_in_order(tmp_path):
    from dfid import benches, io

    rig = benches.random_mimo(2, 1, 4, seed=3)
    assert rig.output_names == ("y0", "y1") and rig.output_units == ("", "")
    data = np.random.default_rng(0).standard_normal((500, 2))
    io.write(tmp_path / "t.npz", io.TimeHistory(data, rig.fs, ["front", "rear"], ["m", "m"]))
    path = _write(
        tmp_path / "r.toml",
        '[rig]\nbench = "random_mimo"\n[rig.options]\nn_outputs = 2\nn_inputs = 1\norder = 4\n'
        'seed = 3\n[target]\nfile = "t.npz"\n',
    )
    np.testing.assert_array_equal(build.target(schema.load(path), rig).history.data, data)


def test_a_target_file_at_another_rate_points_to_the_prepare_table(tmp_path, capsys):
    from dfid import io

    rig = benches.linear()
    target = benches.lap_target(rig, 3)[::2]  # every other sample: 500 Hz
    io.write(tmp_path / "t.npz", io.TimeHistory(target, rig.fs / 2))
    text = '[rig]\nbench = "linear"\n[target]\nfile = "t.npz"\n[model]\ntaps = 100\n'
    bad = _write(tmp_path / "camp.toml", text)
    assert cli.main(["replicate", str(bad), "-q"]) == 2
    err = capsys.readouterr().err
    assert "sampled at 500 Hz, the rig at 1000" in err and "a [target.prepare] table" in err
    prepared = _write(tmp_path / "camp.toml", text + "[run]\niterations = 1\n[target.prepare]\n")
    assert cli.main(["replicate", str(prepared), "-q"]) == 0


def _keys_with_a_default() -> set[str]:
    tables = [*schema.SCHEMA.items(), ("target.prepare", schema.PREPARE)]
    keys = set()
    for table, spec in tables:
        for key in spec:
            try:
                schema.default(table, key)
            except KeyError:  # a description ("none", "the bench's"): no value to repeat
                continue
            keys.add(key)
    return keys


def _wing_modules() -> list[str]:
    import pkgutil

    import dfid.campaign

    found = pkgutil.walk_packages(dfid.campaign.__path__, "dfid.campaign.")
    return sorted(name for _, name, _ in found)


def test_every_module_of_the_wing_is_searched_for_defaults():
    assert {"dfid.campaign.build", "dfid.campaign.sweep.grid", "dfid.campaign.report"} <= set(
        _wing_modules()
    )


@pytest.mark.parametrize("module", _wing_modules())
def test_the_campaign_wing_writes_no_default_of_its_own(module):
    """Each default is written once, in the schema: a builder that reads ``[table] key``
    with a literal fallback (``spec.get("seed", 0)``, ``spec.pop("clip", "updates")``) has
    written it twice, and the two
    drift apart (``[rig] seed`` was documented as 0 and built as None)."""
    import ast
    import inspect

    tree = ast.parse(inspect.getsource(importlib.import_module(module)))
    keys = _keys_with_a_default()
    twice = [
        f"line {node.lineno}: {ast.unparse(node)}"
        for node in ast.walk(tree)
        if isinstance(node, ast.Call)
        and isinstance(node.func, ast.Attribute)
        and node.func.attr in ("get", "pop", "setdefault")
        and len(node.args) == 2
        and isinstance(node.args[0], ast.Constant)
        and node.args[0].value in keys
        and isinstance(node.args[1], ast.Constant)
        and node.args[1].value is not None
    ]
    assert not twice, f"{module} writes a schema default again: {twice}"


def test_a_default_is_the_schemas_value_and_a_description_is_no_value():
    assert schema.default("rig", "seed") == 0
    assert schema.default("model", "seed") == schema.SCHEMA["model"]["seed"].default
    assert schema.default("model", "ridge") == "auto"
    assert schema.default("method", "name") == "newton"
    assert schema.default("target.prepare", "dropout") == schema.PREPARE["dropout"].default
    with pytest.raises(KeyError, match="no default value"):
        schema.default("limits", "min")  # "none": a description
    with pytest.raises(KeyError, match="no default value"):
        schema.default("model", "seconds")  # "the bench's"
    with pytest.raises(KeyError):
        schema.default("rig", "sede")


def test_the_builders_use_the_schemas_defaults(tmp_path, monkeypatch):
    """A campaign that leaves the keys out gets the schema's values where they are used:
    the noise its seed, the bench's identification drive its seed, least squares its ridge."""
    from dfid import rig as rigs

    seen: dict[str, object] = {}
    bench = benches.BENCHES["linear"]
    drive, fit, noisy = bench.drive, ident.lstsq, rigs.SimulatedRig.with_noise

    def drive_seen(rig, seconds, seed):
        seen["drive"] = seed
        return drive(rig, seconds, seed)

    def fit_seen(*args, **kwargs):
        seen["ridge"] = kwargs["ridge"]
        return fit(*args, **kwargs)

    def noise_seen(self, snr_db, seed=None):
        seen["noise"] = seed
        return noisy(self, snr_db, seed)

    monkeypatch.setitem(benches.BENCHES, "linear", dataclasses.replace(bench, drive=drive_seen))
    monkeypatch.setattr(ident, "lstsq", fit_seen)
    monkeypatch.setattr(rigs.SimulatedRig, "with_noise", noise_seen)
    path = _write(
        tmp_path / "c.toml",
        '[rig]\nbench = "linear"\nsnr_db = 60\n[target]\nlap = true\n[model]\ntaps = 50\n',
    )
    cfg = schema.load(path)
    build.model(cfg, build.rig(cfg))
    assert seen == {
        "noise": schema.default("rig", "seed"),
        "drive": schema.default("model", "seed"),
        "ridge": schema.default("model", "ridge"),
    }


def test_an_absent_key_is_its_fields_default_and_the_docs_say_so():
    """Each default is written once, in its field: what :func:`dfid.campaign.spec.default`
    returns, what ``docs/config.md`` shows and what a parsed campaign holds are the one
    value, for every key of every kind."""
    import dataclasses

    from dfid.campaign import inputs

    minimal = {
        inputs.BenchRig: {"bench": "linear"},
        inputs.AcousticRig: {"acoustic": "SISO"},
        inputs.FactoryRig: {"factory": "m:f"},
        inputs.ServiceTarget: {"service": True},
        inputs.LapTarget: {"lap": True},
        inputs.AcousticTarget: {"acoustic": "sine"},
        inputs.FileTarget: {"file": "t.npz"},
        inputs.FileModel: {"file": "m.npz"},
    }
    page = reference.markdown()
    checked = 0
    for table, kinds in [*schema.KINDS.items(), ("target.prepare", (inputs.Prepare,))]:
        for kind in kinds:
            made = kind(**minimal.get(kind, {}))
            for f in dataclasses.fields(kind):
                if "key" not in f.metadata:
                    continue
                spec = f.metadata["key"]
                value = getattr(made, f.name)
                if spec.has_value:
                    assert schema.default(table, f.name) == value, f"[{table}] {f.name}"
                    checked += 1
                elif f.name not in minimal.get(kind, {}):
                    assert value in (None, (), {}), f"[{table}] {f.name} = {value!r}"
                section = page.split(f"\n## [{table}]\n")[1].split("\n## ")[0]
                row = next(x for x in section.splitlines() if x.startswith(f"| `{f.name}` |"))
                if spec.default is not None:
                    literal = spec.kind in ("str", "switch", "ridge")
                    assert reference._show(spec.default, literal) in row, (table, f.name, row)
    assert checked > 20


def test_a_campaign_is_parsed_into_its_kinds_with_every_default_filled_in():
    import tomllib

    from dfid.campaign import controls, inputs

    c = schema.parse(tomllib.loads(GOOD), "c.toml", "/base")
    assert isinstance(c.rig, inputs.BenchRig) and c.rig.seed == 0 and c.rig.snr_db is None
    assert isinstance(c.target, inputs.ServiceTarget)
    assert isinstance(c.model, inputs.IdentifiedModel) and c.model.ridge == "auto"
    assert c.method == controls.Method("pt", {"safety": 0.5})
    assert c.limits.clip == "updates" and c.run.relax and c.run.relax_tol == 0.0
    assert c.path("t.npz") == Path("/base/t.npz") and c.source == "c.toml"
    raw = tomllib.loads(GOOD)
    raw["run"] = {"slices": [[1.0, 2.0], [3.0, 4.0]], "ramp": [0.5, 1.0]}
    run = schema.parse(raw).run
    assert run.slices == ((1.0, 2.0), (3.0, 4.0)) and run.ramp == (0.5, 1.0)
    with pytest.raises(dataclasses.FrozenInstanceError):
        c.run.iterations = 3  # type: ignore[misc]


@pytest.mark.parametrize(
    "text, message",
    [
        ('[rig]\nfactory = "m:f"\nseed = 3', r"\[rig\] seed: applies only to a bench or the"),
        ('[rig]\nacoustic = "SISO"\nsnr_db = 20.0', r"\[rig\] snr_db: applies only to a bench"),
        ('[rig]\nbench = "linear"\nlayout = "shifted"', r"\[rig\] layout: applies only to the"),
        ('[target]\nfile = "t.npz"\nseed = 2', r"\[target\] seed: applies only to a service"),
        ('[model]\nfile = "m.npz"\ntaps = 20', r"\[model\] taps: applies only to a model ident"),
        ("[rig]\n", r"\[rig\]: needs exactly one of bench, acoustic, factory \(got none\)"),
        ("[stop]\nexponent = 4.0", r"\[stop\] exponent: sets how a bound is measured"),
    ],
)
def test_a_key_of_another_kind_is_refused_naming_the_kinds_it_applies_to(text, message):
    import tomllib

    raw = tomllib.loads(GOOD)
    given = tomllib.loads(text)
    for table, keys in given.items():
        raw[table] = {**({} if table in ("rig", "model", "stop") else raw[table]), **keys}
    if "rig" in given and "acoustic" in given["rig"]:
        raw["target"] = {"acoustic": "sine"}
    if "rig" in given and "factory" in given["rig"]:
        raw["model"] = {"file": "m.npz"}
    if "target" in given:
        raw["target"] = given["target"]
    with pytest.raises(schema.ConfigError, match=message):
        schema.parse(raw, "c.toml")


def test_a_single_level_ramp_reaches_the_runs_as_a_schedule(tmp_path):
    """``ramp = 0.5`` is a number, not a list: it used to reach the replay as one and fail."""
    from dfid.campaign import Session

    path = _write(
        tmp_path / "ramp.toml", GOOD.replace("iterations = 3", "iterations = 3\nramp = 0.5")
    )
    assert build.run_options(schema.load(path))["ramp"] == (0.5,)
    assert cli.main(["replicate", str(path), "-q"]) == 0
    levels = [r.get("level", 1.0) for r in Session.open(tmp_path / "ramp-session").runs[1:]]
    assert levels == [0.5, 1.0]


def test_a_missing_or_broken_file_names_the_key_that_names_it(tmp_path, capsys):
    (tmp_path / "broken.npz").write_text("x,y\n1,2\n")
    for table, text, words in (
        ("target", 'file = "missing.npz"', "no file"),
        ("target", 'file = "broken.npz"', "malformed"),
    ):
        path = _write(
            tmp_path / "c.toml",
            f'[rig]\nbench = "linear"\n[{table}]\n{text}\n[model]\ntaps = 64\nseconds = 3.0\n',
        )
        assert cli.main(["replicate", str(path), "-q"]) == 2
        err = capsys.readouterr().err
        assert f"c.toml: [{table}] file: " in err and words in err, err
    path = _write(
        tmp_path / "f.toml",
        '[rig]\nfactory = "m:f"\n[target]\nfile = "t.npz"\n[model]\ndrive = "missing.csv"\n',
    )
    (tmp_path / "m.py").write_text(
        "from dfid import benches\n\ndef f():\n    return benches.linear()\n"
    )
    from dfid import io

    io.write(tmp_path / "t.npz", io.TimeHistory(np.zeros((2000, 1)), benches.linear().fs))
    assert cli.main(["replicate", str(path), "-q"]) == 2
    err = capsys.readouterr().err
    assert "f.toml: [model] drive: no file" in err, err
