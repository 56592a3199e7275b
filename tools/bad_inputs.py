"""Bad input, systematically: every public entry point below is called with each of its
arguments replaced in turn by a bad value of that argument's kind (NaN, inf, empty, the
wrong shape or dtype, zero, negative, huge, a string, None), each call in a worker process
under a 4 GB address-space limit and a 20 s alarm. Prints the tally per entry point:

- *specific*: a dfid exception (``ParameterError``, ``ShapeError``, ``NonFiniteError``, ...)
  or ``MemoryError`` for a size beyond the machine;
- *TypeError*: Python's own word for a value of the wrong type (a string for a number);
- *generic*: any other exception (a defect: numpy's, scipy's, an IndexError, ...);
- *accepted*: it ran (some bad values are legitimate: an int for a float), and *garbage*
  where it returned something that is not finite;
- *hang*, *crash*: defects.

    python tools/bad_inputs.py [--show generic]
"""

from __future__ import annotations

import argparse
import collections
import multiprocessing as mp
import resource
import signal
import warnings

import numpy as np

K = 400  # samples of every signal


def _signals() -> dict:
    rng = np.random.default_rng(0)
    u = rng.standard_normal((K, 1))
    y = np.convolve(u[:, 0], [0.0, 1.0, 0.5])[:K, None]
    return {"u": u, "y": y, "d": y.copy()}


def _entries() -> dict:
    """name: (callable, good positional args, good keyword args, kinds by argument)."""
    import dfid
    from dfid import acoustic, alignment, benches, ident, inverse, metrics, prepare, signals

    s = _signals()
    u, y = s["u"], s["y"]
    model = dfid.FirModel(np.array([[[0.0, 1.0, 0.5]]]), 100.0)
    limits = dfid.DriveLimits(min=-5.0, max=5.0, max_rate=1e4)
    rig = benches.linear()
    target = benches.service_target(rig)[:2000]
    tf = ident.fit_tf(model, 2, 2)
    out = {
        "ident.lms": (ident.lms, [u, y, 4], {"fs": 100.0, "passes": 2}),
        "ident.lstsq": (ident.lstsq, [u, y, 4], {"fs": 100.0}),
        "ident.h1": (ident.h1, [u, y, 100.0], {"nperseg": 64}),
        "ident.frf": (ident.frf, [u, y, 100.0], {"nperseg": 64, "estimator": "h2"}),
        "ident.era": (ident.era, [np.array([[[0.0, 1.0, 0.5, 0.25, 0.1, 0.05]]])], {"fs": 100.0}),
        "ident.fit_tf": (ident.fit_tf, [model, 2, 2], {}),
        "ident.uncovered": (ident.uncovered, [u, y, 100.0], {}),
        "inverse.lstsq_inverse": (inverse.lstsq_inverse, [model, 8, 2], {}),
        "inverse.fxlms_inverse": (inverse.fxlms_inverse, [model, 8, 2, u], {"passes": 2}),
        "inverse.zmetc_inverse": (inverse.zmetc_inverse, [tf, 8], {}),
        "FirModel": (dfid.FirModel, [model.taps, 100.0], {}),
        "FirModel.simulate": (model.simulate, [u], {}),
        "FirModel.frf": (model.frf, [np.array([1.0, 10.0])], {}),
        "metrics.nee_db": (metrics.nee_db, [y - 0.9 * y, y], {}),
        "metrics.spectral_nee_db": (metrics.spectral_nee_db, [0.9 * y, y, 100.0], {}),
        "metrics.rms_ratio_db": (metrics.rms_ratio_db, [0.9 * y, y], {}),
        "metrics.pseudo_damage_ratio": (metrics.pseudo_damage_ratio, [0.9 * y, y], {}),
        "metrics.rainflow": (metrics.rainflow, [y[:, 0]], {}),
        "metrics.trac": (metrics.trac, [0.9 * y, y], {}),
        "metrics.srs": (metrics.srs, [y, 100.0, np.array([5.0, 10.0])], {}),
        "metrics.global_rms_error": (metrics.global_rms_error, [0.9 * y, y, 100.0], {}),
        "metrics.asd_error": (metrics.asd_error, [0.9 * y, y, 100.0], {}),
        "DriveLimits": (dfid.DriveLimits, [], {"min": -1.0, "max": 1.0, "max_rate": 10.0}),
        "DriveLimits.check": (limits.check, [u, 100.0], {}),
        "DriveLimits.clip": (limits.clip, [u, 100.0], {}),
        "signals.white_pink_noise": (signals.white_pink_noise, [2.0, 100.0], {"seed": 1}),
        "signals.chirp": (signals.chirp, [2.0, 100.0, 1.0, 20.0], {}),
        "signals.iso8608_road": (signals.iso8608_road, [2.0, 100.0], {"speed": 10.0}),
        "signals.taper": (signals.taper, [u, 100.0, 0.1], {}),
        "benches.random_mimo": (benches.random_mimo, [2, 2, 4], {"seed": 1}),
        "benches.lap_target": (benches.lap_target, [rig, 1], {}),
        "alignment.align": (alignment.align, [y, y], {"fs": 100.0}),
        "prepare.prepare": (prepare.prepare, [y, 100.0], {}),
        "acoustic.identify_paths": (
            acoustic.identify_paths,
            [benches.linear()],
            {"taps": 16, "seconds": 0.5, "gap": 0.1, "amplitude": 100.0},
        ),
        "SimulatedRig.run": (rig.run, [np.zeros((50, 1))], {}),
        "SimulatedRig.with_noise": (rig.with_noise, [40.0], {"seed": 1}),
    }
    drive = benches.BENCHES["linear"].drive(rig, 5.0, 7)
    fitted = ident.lstsq(drive, rig.run(drive), 300, fs=rig.fs)
    for name in ("newton", "pt", "freq_ilc"):
        method = dfid.methods.build(name, fitted)
        out[f"replicate[{name}]"] = (dfid.replicate, [rig, target, method, 2], {})
    return out


def _bad(value) -> list[tuple[str, object]]:
    """Bad values of ``value``'s kind."""
    if isinstance(value, np.ndarray):
        out = []
        if value.size:
            for label, v in (("nan", np.nan), ("inf", np.inf)):
                b = value.astype(float).copy()
                b.flat[min(3, b.size - 1)] = v
                out.append((label, b))
        out += [
            ("empty", value[:0]),
            ("3-D", value[None, ...] if value.ndim < 3 else value[..., None]),
            ("complex", value.astype(complex) * (1 + 1j)),
            ("object", value.astype(object)),
            ("zeros", np.zeros_like(value, dtype=float)),
            ("string", "x"),
            ("None", None),
        ]
        if value.ndim == 2:
            out.append(("2 channels", np.repeat(value, 2, axis=1)))
            out.append(("half length", value[: len(value) // 2]))
        return out
    if isinstance(value, bool):
        return [("string", "x"), ("None", None)]
    if isinstance(value, (int, float)):
        return [
            ("zero", 0),
            ("negative", -1),
            ("nan", float("nan")),
            ("inf", float("inf")),
            ("huge", 10**12),
            ("fraction", 0.5),
            ("string", "x"),
            ("None", None),
        ]
    if isinstance(value, str):
        return [("unknown", "nope"), ("None", None), ("number", 3)]
    return [("None", None), ("string", "x"), ("number", 3)]


def _finite(result) -> bool:
    try:
        if isinstance(result, np.ndarray) and result.dtype.kind in "fc":
            return bool(np.all(np.isfinite(result)))
        if isinstance(result, tuple):
            return all(_finite(r) for r in result)
        for attr in ("taps", "data", "nee_db", "H"):
            if hasattr(result, attr):
                return _finite(np.asarray(getattr(result, attr)))
    except Exception:  # noqa: BLE001 - a result we cannot judge counts as finite
        return True
    return True


class _Hang(Exception):
    pass


def _alarm(signum, frame):
    raise _Hang


def _case(job: tuple[str, str, str]) -> tuple[str, str, str, str]:
    from dfid.exceptions import DfidError

    name, where, label = job
    fn, args, kwargs = ENTRIES[name]
    args, kwargs = list(args), dict(kwargs)
    if where.startswith("arg"):
        value = dict(_bad(args[int(where[3:])]))[label]
        args[int(where[3:])] = value
    else:
        kwargs[where] = dict(_bad(kwargs[where]))[label]
    signal.signal(signal.SIGALRM, _alarm)
    signal.alarm(20)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            result = fn(*args, **kwargs)
        outcome, detail = ("accepted", "") if _finite(result) else ("garbage", "")
    except (DfidError, MemoryError) as exc:  # MemoryError: Python's word for "too large"
        outcome, detail = "specific", type(exc).__name__
    except TypeError as exc:
        outcome, detail = "TypeError", str(exc)[:80]
    except _Hang:
        outcome, detail = "hang", ""
    except Exception as exc:  # noqa: BLE001 - what this counts
        outcome, detail = "generic", f"{type(exc).__name__}: {str(exc)[:80]}"
    finally:
        signal.alarm(0)
    return name, f"{where}={label}", outcome, detail


def _limit() -> None:
    resource.setrlimit(resource.RLIMIT_AS, (4 << 30, 4 << 30))


ENTRIES: dict = {}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--show", nargs="*", default=["generic", "garbage", "hang", "crash"])
    args = parser.parse_args()
    ENTRIES.update(_entries())
    jobs = []
    for name, (_, pos, kw) in ENTRIES.items():
        for i, v in enumerate(pos):
            jobs += [(name, f"arg{i}", label) for label, _ in _bad(v)]
        for k, v in kw.items():
            jobs += [(name, k, label) for label, _ in _bad(v)]
    ctx = mp.get_context("fork")
    tally: dict[str, collections.Counter] = collections.defaultdict(collections.Counter)
    shown = []
    with ctx.Pool(2, initializer=_limit, maxtasksperchild=50) as pool:
        pending = {job: pool.apply_async(_case, (job,)) for job in jobs}
        for job, result in pending.items():
            try:
                name, case, outcome, detail = result.get(timeout=60)
            except mp.TimeoutError:
                name, case, outcome, detail = job[0], f"{job[1]}={job[2]}", "hang", ""
            except Exception as exc:  # noqa: BLE001 - the worker died
                name, case, outcome, detail = job[0], f"{job[1]}={job[2]}", "crash", str(exc)
            tally[name][outcome] += 1
            if outcome in args.show:
                shown.append(f"{name}({case}): {outcome} {detail}")
    kinds = ["specific", "TypeError", "accepted", "generic", "garbage", "hang", "crash"]
    print(f"{len(jobs)} bad-input cases over {len(ENTRIES)} entry points")
    print("| entry point | " + " | ".join(kinds) + " |")
    print("|---|" + "---|" * len(kinds))
    total: collections.Counter = collections.Counter()
    for name, counts in tally.items():
        total.update(counts)
        print(f"| {name} | " + " | ".join(str(counts[k]) for k in kinds) + " |")
    print("| **all** | " + " | ".join(str(total[k]) for k in kinds) + " |")
    for line in shown:
        print(line)


if __name__ == "__main__":
    main()
