"""Durability-size scaling: wall time, CPU time and peak RSS of every campaign step for
records of K samples on two 7-input × 12-output rigs, with the growth exponent in K.

Rigs: ``fir``, a random stable 7 × 12 plant (``benches.random_mimo``, 12 states) as a
1000-tap FIR (``ModelRig``); ``seven_post``, the full vehicle (``benches.seven_post``). Each
step runs in a fresh process, so its peak RSS (VmHWM, reset after the data are made) is its
own; the signals themselves are reported beside it. Ratios are against scipy's
``oaconvolve`` applying the same 84-path bank once, measured in the same process.

    python benches/python/scale.py                 # K = 75 k, 300 k, 1.2 M (about 30 min)
    python benches/python/scale.py --quick         # K = 10 k only: keeps the script alive
    python benches/python/scale.py --sizes 300000 --rigs fir --steps lstsq newton
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import os
import tempfile
import time
from pathlib import Path

import numpy as np

Q = 1000
FS = 1000.0
STEPS = (
    "oaconvolve",
    "rig run",
    "lstsq",
    "lms pass",
    "simulate",
    "pt start",
    "pt update",
    "newton start",
    "newton update",
    "pt iteration",
    "newton iteration",
    "metrics",
    "clip",
    "rainflow",
)


def _vm(field: str) -> float:
    """A /proc/self/status field in MiB."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith(field + ":"):
            return int(line.split()[1]) / 1024
    return float("nan")


def _reset_peak() -> None:
    try:
        Path("/proc/self/clear_refs").write_text("5")
    except OSError:
        pass


def make(rig_name: str, k: int, cache: Path | None = None):
    """The rig, its model (the true FIR for ``fir``, a least-squares fit for the car), a
    band-limited drive within the limits, the target of that drive, an identification drive
    of K samples and the ridge a fit on it needs. The car's fit is kept in ``cache`` for the
    other steps of the same K (each step runs in a process of its own)."""
    import scipy.signal

    from dfid import FirModel, ModelRig, benches, ident, seven_post

    rng = np.random.default_rng(0)
    if rig_name == "fir":
        plant = benches.random_mimo(12, 7, 12, seed=1)
        impulse = np.zeros((Q, 7))
        taps = np.zeros((12, 7, Q))
        for j in range(7):
            impulse[:] = 0.0
            impulse[0, j] = 1.0
            taps[:, j, :] = plant.run(impulse).T
        model = FirModel(taps, FS)
        rig = ModelRig(model)
        sos = scipy.signal.butter(4, 100.0, fs=FS, output="sos")
        drive = scipy.signal.sosfilt(sos, rng.standard_normal((k, 7)), axis=0)
        target = rig.run(drive)
        excite, ridge = rng.standard_normal((k, 7)), 0.0
    else:
        rig = benches.seven_post()
        target, drive = benches.service_target(rig, seconds=k / FS, seed=0, return_drive=True)
        excite, ridge = seven_post.identification_drive(k / FS, seed=1), 1e-4
        n = min(k, 120_000)
        kept = None if cache is None else cache / f"{rig_name}-{k}.npz"
        if kept is not None and kept.exists():
            with np.load(kept) as f:
                model = FirModel(f["taps"], float(f["fs"]))
        else:
            model = ident.lstsq(excite[:n], rig.run(excite[:n]), Q, fs=FS, ridge=ridge)
            if kept is not None:
                np.savez(kept, taps=model.taps, fs=model.fs)
    return rig, model, drive, target, excite, ridge


def run_step(rig_name: str, k: int, step: str, cache: Path, out: mp.Queue) -> None:
    try:
        out.put(_step(rig_name, k, step, cache))
    except BaseException:
        import traceback

        out.put({"error": traceback.format_exc()})


def _step(rig_name: str, k: int, step: str, cache: Path) -> dict:
    import scipy.signal

    import dfid
    import dfid.io
    from dfid import ident, metrics
    from dfid.campaign import Session
    from dfid.campaign import run as record_runs
    from dfid.rig import channels_of

    rig, model, drive, target, excite, ridge = make(rig_name, k, cache)
    measured = rig.run(excite) if step in ("lstsq", "lms pass") else None
    # The run being corrected: the drive 20 % short of the target's (what an early run plays).
    corrected = step not in ("rig run", "pt iteration", "newton iteration")  # not a campaign's
    response = rig.run(0.8 * drive) if corrected else None
    error = target - response if response is not None else None
    rss_signals = (drive.nbytes + target.nbytes) / 2**20
    work = {}

    def campaign(method) -> float:
        """Three runs through a session, the rig's own runs not counted. Returns the first
        iteration (the method's start, run 1's bookkeeping and the first update, until run 2
        plays) and puts a later one in ``work["later"]`` (run 2's bookkeeping and an update
        that refits the model from runs 1 and 2)."""
        with tempfile.TemporaryDirectory() as tmp:
            s = Session.create(
                Path(tmp) / "s", rig=rig, target=dfid.io.TimeHistory(target, FS), model=model
            )
            runs: list[tuple[float, float]] = []

            class Timed:
                def __init__(self, inner):
                    self.__dict__.update(channels_of(inner))
                    self.inner = inner

                def run(self, u):
                    t0 = time.perf_counter()
                    y = self.inner.run(u)
                    runs.append((t0, time.perf_counter()))
                    return y

            t0 = time.perf_counter()
            record_runs(s, Timed(rig), method, iterations=3, clip=True)
            work["later"] = runs[2][0] - runs[1][1]
            return runs[1][0] - t0 - (runs[0][1] - runs[0][0])

    if step in ("pt update", "newton update"):
        method = dfid.PTFxLMS(model) if step == "pt update" else dfid.NewtonILC(model)
        method.start(target, FS)
    _reset_peak()
    base = _vm("VmRSS")
    cpu0, t0 = time.process_time(), time.perf_counter()
    if step == "oaconvolve":

        def bank() -> None:
            for i in range(model.n_outputs):
                acc = np.zeros(k)
                for j in range(model.n_inputs):
                    acc += scipy.signal.oaconvolve(drive[:, j], model.taps[i, j])[:k]

        # The reference every ratio divides by: the median of three.
        times = []
        for _ in range(3):
            t1 = time.perf_counter()
            bank()
            times.append(time.perf_counter() - t1)
        wall = float(np.median(times))
    elif step == "rig run":
        rig.run(drive)
    elif step == "lstsq":
        ident.lstsq(excite, measured, Q, fs=FS, ridge=ridge)
    elif step == "lms pass":
        ident.lms(excite, measured, Q, fs=FS, passes=1, score_passes=False, check=False)
    elif step == "simulate":
        model.simulate(drive)
    elif step == "pt start":
        dfid.PTFxLMS(model).start(target, FS)
    elif step == "newton start":
        dfid.NewtonILC(model).start(target, FS)
    elif step in ("pt update", "newton update"):
        method.update(0.8 * drive, response, error)
        work["history"] = method.history[-1]
    elif step == "pt iteration":
        wall = campaign(dfid.PTFxLMS(model))
    elif step == "newton iteration":
        wall = campaign(dfid.NewtonILC(model))
    elif step == "metrics":
        metrics.TargetMetrics(target, FS).summary(response)
    elif step == "clip":
        rig_limits = rig.limits or dfid.DriveLimits(max_rate=1e3)
        rig_limits.clip(drive, FS)
    elif step == "rainflow":
        metrics.pseudo_damage(response)
    else:
        raise ValueError(step)
    elapsed = time.perf_counter() - t0
    if step.endswith("iteration") or step == "oaconvolve":
        elapsed = wall
    return {
        "wall": elapsed,
        "cpu": (time.process_time() - cpu0) / (3 if step == "oaconvolve" else 1),
        "peak": _vm("VmHWM"),
        "before": base,
        "signals": rss_signals,
        **work,
    }


def measure(rig_name: str, k: int, step: str, cache: Path) -> dict:
    ctx = mp.get_context("spawn")
    q: mp.Queue = ctx.Queue()
    p = ctx.Process(target=run_step, args=(rig_name, k, step, cache, q))
    p.start()
    result = q.get()
    p.join()
    if "error" in result:
        raise RuntimeError(f"{rig_name}, K = {k}, {step}:\n{result['error']}")
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--sizes", type=int, nargs="+")
    parser.add_argument("--rigs", nargs="+", default=["fir", "seven_post"])
    parser.add_argument("--steps", nargs="+", default=list(STEPS))
    args = parser.parse_args()
    sizes = args.sizes or ([10_000] if args.quick else [75_000, 300_000, 1_200_000])
    steps = [s.replace("_", " ") for s in args.steps]
    if "oaconvolve" not in steps:
        steps.insert(0, "oaconvolve")
    print(f"cores {os.cpu_count()}, Q = {Q}, 7 inputs x 12 outputs, fs = {FS:g} Hz")
    cache = tempfile.TemporaryDirectory()
    for rig_name in args.rigs:
        table = {s: {} for s in steps}
        for k in sizes:
            for s in steps:
                table[s][k] = measure(rig_name, k, s, Path(cache.name))
        rows = list(steps)
        for s in steps:
            if s.endswith("iteration"):
                # The later iteration: its CPU time is not measured apart (the whole campaign's
                # is shown), its peak RSS is the campaign's.
                table[f"{s}, later"] = {k: {**r, "wall": r["later"]} for k, r in table[s].items()}
                rows.insert(rows.index(s) + 1, f"{s}, later")
        print(f"\n{rig_name}: wall s (CPU s) / peak RSS MiB (signals MiB) / ratio to oaconvolve")
        header = "".join(f"{f'K = {k:,}':>38}" for k in sizes)
        # The exponent over every size, and over all but the smallest: a 75 k record still
        # fits the cache, and the steps that only stream the record through memory (clip,
        # rainflow) run 3-4 times faster per sample there than on any larger one.
        print(f"{'step':<25}{header}{'exponent':>10}{'w/o first':>10}")
        for s in rows:
            cells = []
            for k in sizes:
                r = table[s][k]
                ratio = r["wall"] / table["oaconvolve"][k]["wall"]
                cells.append(
                    f"{r['wall']:8.2f} ({r['cpu']:7.2f}) {r['peak']:6.0f} ({r['signals']:4.0f})"
                    f" {ratio:6.2f}x"
                )
            walls = [table[s][k]["wall"] for k in sizes]
            exponent = np.polyfit(np.log(sizes), np.log(walls), 1)[0] if len(sizes) > 1 else 0
            upper = np.polyfit(np.log(sizes[1:]), np.log(walls[1:]), 1)[0] if len(sizes) > 2 else 0
            print(
                f"{s:<25}" + "".join(f"{c:>38}" for c in cells) + f"{exponent:10.2f}{upper:10.2f}"
            )
        for s in ("pt update", "newton update"):
            if s in table:
                info = {k: table[s][k].get("history") for k in sizes}
                print(f"{s} diagnostics: {info}")


if __name__ == "__main__":
    main()
