"""The acceptance matrix: every bench, on targets drawn from documented distributions that
nobody tuned for, with the identification drive's seed and the measurement noise drawn too.
Defaults are chosen on the matrix's worst case, never on one target.

Suites:

- ``methods``: per bench and method, a campaign as a user gets it (a least-squares model
  from the bench's own identification drive at a campaign's ridge, ``"auto"``, or at
  ``--ridge``; the method at its defaults or at ``--option``),
  run for the largest of ``--runs`` updates. Printed per bench and method, median and worst
  over the targets: the worst channel's NEE after each of ``--runs`` updates (the last
  accepted run's), the first update's outcome (its worst-channel NEE, and on how many targets
  it was accepted), the runs rejected and clipped to the limits, and the computing time
  per update (rig time left out). On a noisy rig the error is measured through the noise;
  ``clean`` is the final drive's worst NEE on the noise-free rig.
- ``lms``: ``ident.lms`` at its defaults against the thesis's plain LMS at 0.1 of the eq
  2.28 bound, with the same passes, on a held-out drive (worst over the cases of the
  difference, and each one's median and worst NEE). The identification drive is the
  thesis's white-pink noise about an offset, tapered in from zero; on one case in four it
  carries an event, a burst at 6-12 times its RMS for 0.1-0.5 s (a pothole in a road
  record).

The distributions (case ``i`` of a bench draws from ``numpy.random.default_rng([b, i])``):

- SISO benches (``linear``, ``piecewise_linear``, ``mild_cubic``, ``harsh_cubic``) and the
  quarter car: :func:`dfid.benches.lap_target` (race laps: 15-40 s, 3-8 speed components,
  road classes B-D carrying 10-40 % of the load, band-limited at 20-60 Hz; the quarter car:
  white-pink force and road over a random band within 1-60 Hz); the drive reversed in time
  on one case in four.
- ``seven_post``: :func:`dfid.seven_post.road_load`, ``--seconds`` long (default 180 s), two
  adjacent ISO 8608 classes from A-E, speeds within 5-40 m/s (braking at up to 0.8 g,
  cornering at up to 0.5 g: the route's events), track coherence 0.1-0.9; reversed in time
  on one case in four.
- ``random_mimo``: a 6 x 6 random stable minimum-phase plant of order 8 (its seed drawn),
  band-limited noise drives (:func:`dfid.benches.lap_target`).
- ``road_fir``: a 6-channel measured road file on a 6 x 6 FIR rig, the issue's case without
  its file: the targets are six channels of a 7-post road load (the four wheel accelerations
  and two body accelerations, drawn as ``seven_post``'s, ``ROAD_FIR_SECONDS`` long),
  resampled to 256 Hz and each scaled to unit RMS: a record another system measured, not the
  rig's response to a drive. The rig is ``random_mimo`` 6 x 6 of order 8 at 256 Hz (its seed
  drawn; minimum phase, so every target is within reach), identified from 60 s of white
  noise with 128 taps. A drawn plant whose frequency response has a condition number over
  ``ROAD_FIR_CONDITION`` on some line is drawn again: ``random_mimo``'s pole placement
  gave one of the first ten draws a condition of 1.4e10, which no rig's actuators and
  sensors have.
- ``acoustic_room``: the simulated room of chapter 7 (:class:`dfid.daq.AcousticRoom`, its
  noise, latency and clock drift seeded per case), 2 x 2, identified by ``identify_paths``
  and replicated by ``measured_in_the_loop`` (the documented workflow); targets are the
  room's response to band-limited noise on both speakers (a band from 150-400 Hz to
  1500-3500 Hz, 8.3 s). Scored by the worst microphone's spectral NEE; the room's own
  noise only.
- Every case: the identification drive's seed drawn from 0-9999; the measurement noise at
  none, 60, 40 and 30 dB SNR in turn (``--snr``).

    python benches/python/acceptance.py [--suite methods lms] [--benches ...]
        [--methods newton pt] [--targets 10] [--runs 5 10 20] [--seconds 180]
        [--option newton.ridge=1e-6] [--ridge auto] [--jobs 2] [--json FILE] [--quick]

``make acceptance`` runs the full matrix; CI runs ``--quick`` (one short target per bench).
"""

from __future__ import annotations

import argparse
import json
import os
import time
import tomllib
import warnings
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass

import numpy as np

SISO = ("linear", "piecewise_linear", "mild_cubic", "harsh_cubic")
BENCHES = (*SISO, "quarter_car", "seven_post", "random_mimo", "road_fir", "acoustic_room")
SNRS = (None, 60.0, 40.0, 30.0)
ACOUSTIC_SECONDS = 100_000 / 12_000  # the room's target length (s)
ROAD_FIR_SECONDS = 300.0  # the road file: 300 s at 256 Hz
ROAD_FIR_FS = 256.0
ROAD_FIR_CHANNELS = [0, 1, 2, 3, 8, 9]  # the 7-post's wheel and two body accelerations
ROAD_FIR_IDENTIFICATION = (60.0, 128)  # seconds of white noise, taps
ROAD_FIR_CONDITION = 1e3


@dataclass(frozen=True)
class Case:
    """One target of the matrix, reproducible from its fields alone."""

    bench: str
    index: int
    snr: float | None
    ident_seed: int
    target_seed: int
    reversed: bool
    road: tuple | None = None  # seven_post: (classes, speed, coherence, seconds)
    plant_seed: int | None = None  # random_mimo; acoustic_room: the room's noise and latency
    band: tuple | None = None  # acoustic_room: the target's band (Hz)


def draw(bench: str, index: int, snrs: tuple, seconds: float) -> Case:
    """Case ``index`` of ``bench``, drawn from its documented distribution."""
    rng = np.random.default_rng([BENCHES.index(bench), index])
    ident_seed, target_seed = (int(s) for s in rng.integers(0, 10_000, 2))
    road = plant = band = None
    if bench in ("seven_post", "road_fir"):
        first = int(rng.integers(0, 4))
        lo = float(rng.uniform(5, 25))
        road = (
            ("ABCDE"[first], "ABCDE"[first + 1]),
            (lo, float(rng.uniform(lo + 5, 40))),
            float(rng.uniform(0.1, 0.9)),
            seconds if bench == "seven_post" else min(seconds, ROAD_FIR_SECONDS),
        )
    if bench in ("random_mimo", "road_fir", "acoustic_room"):
        plant = int(rng.integers(0, 10_000))
    while bench == "road_fir" and road_fir_condition(plant) > ROAD_FIR_CONDITION:
        plant = int(rng.integers(0, 10_000))
    if bench == "acoustic_room":
        band = (float(rng.uniform(150, 400)), float(rng.uniform(1500, 3500)))
    return Case(
        bench,
        index,
        None if bench == "acoustic_room" else snrs[index % len(snrs)],  # the room's own noise
        ident_seed,
        target_seed,
        bool(rng.uniform() < 0.25),
        road,
        plant,
        band,
    )


def make_rig(case: Case):
    from dfid import benches
    from dfid.daq import AcousticRoom

    if case.bench == "acoustic_room":
        return AcousticRoom(seed=case.plant_seed)
    if case.bench == "random_mimo":
        return benches.random_mimo(6, 6, 8, seed=case.plant_seed)
    if case.bench == "road_fir":
        return benches.random_mimo(6, 6, 8, seed=case.plant_seed, fs=ROAD_FIR_FS)
    return benches.BENCHES[case.bench].make()


def target_of(case: Case, clean) -> np.ndarray:
    """The case's target: the clean rig's response to an exact drive; for ``road_fir``, a
    record of another rig (see the module docstring)."""
    from dfid import benches, seven_post

    if case.bench == "road_fir":
        return road_file(case)
    if case.road is not None:
        classes, speed, coherence, seconds = case.road
        drive = seven_post.road_load(
            seconds, case.target_seed, speed=speed, classes=classes, coherence=coherence
        )
    elif case.band is not None:
        drive = band_noise(clean.fs, case.band, case.target_seed)
    else:
        _, drive = benches.lap_target(clean, case.target_seed, return_drive=True)
    if case.reversed:
        drive = np.ascontiguousarray(drive[::-1])
    return clean.run(drive)


def road_fir_condition(seed: int) -> float:
    """The largest condition number of ``road_fir``'s plant ``seed`` over 257 lines."""
    from dfid import StateSpace, benches

    p = benches.random_mimo(6, 6, 8, seed=seed, fs=ROAD_FIR_FS).plant
    H = StateSpace(p.A, p.B, p.C, p.D, ROAD_FIR_FS).frf(np.linspace(0, ROAD_FIR_FS / 2, 257))
    s = np.linalg.svd(H, compute_uv=False)
    return float((s[:, 0] / s[:, -1]).max())


def road_file(case: Case) -> np.ndarray:
    """``road_fir``'s target: six channels of a 7-post road load at 256 Hz, unit RMS each."""
    import scipy.signal

    from dfid import benches, seven_post

    classes, speed, coherence, seconds = case.road
    drive = seven_post.road_load(
        seconds, case.target_seed, speed=speed, classes=classes, coherence=coherence
    )
    car = benches.seven_post()
    y = car.run(drive)[:, ROAD_FIR_CHANNELS]
    y = scipy.signal.resample_poly(y, int(ROAD_FIR_FS), int(car.fs), axis=0)
    if case.reversed:
        y = y[::-1]
    return np.ascontiguousarray(y / np.sqrt(np.mean(y**2, axis=0)))


def band_noise(fs: float, band: tuple, seed: int, seconds: float = ACOUSTIC_SECONDS) -> np.ndarray:
    """Two speakers' band-limited noise at half full scale, faded in and out (50 ms)."""
    import scipy.signal

    from dfid import signals

    sos = scipy.signal.butter(4, band, "bandpass", fs=fs, output="sos")
    rng = np.random.default_rng(seed)
    x = scipy.signal.sosfiltfilt(sos, rng.standard_normal((int(seconds * fs), 2)), axis=0)
    return signals.taper(x * 0.5 / np.abs(x).max(axis=0), fs, 0.05)


def identify(case: Case, rig, ridge: float | str | None = None):
    """The least-squares model from the bench's own identification drive, at a campaign's
    ridge (:data:`dfid.ident.CAMPAIGN_RIDGE`) unless given one."""
    from dfid import benches, ident

    if case.bench == "road_fir":
        spec = benches.BENCHES["random_mimo"]
        seconds, taps = ROAD_FIR_IDENTIFICATION
    else:
        spec = benches.BENCHES[case.bench]
        seconds, taps = spec.seconds, spec.taps
    drive = spec.drive(rig, seconds, case.ident_seed)
    chosen = ident.CAMPAIGN_RIDGE if ridge is None else ridge
    return ident.lstsq(drive, rig.run(drive), taps, fs=rig.fs, ridge=chosen)


class TimedRig:
    """A rig that keeps the time spent in its runs, so computing can be told apart."""

    def __init__(self, rig):
        from dfid.rig import channels_of

        self.__dict__.update(channels_of(rig))
        self._rig = rig
        self.seconds = 0.0

    def run(self, drive):
        t = time.perf_counter()
        try:
            return self._rig.run(drive)
        finally:
            self.seconds += time.perf_counter() - t


def campaign(job: tuple) -> dict:
    """One case of the ``methods`` suite."""
    from threadpoolctl import threadpool_limits

    import dfid
    from dfid import methods

    case, method, options, updates, ridge = job
    warnings.simplefilter("ignore")  # the table is the point here, not the warnings
    if case.bench == "acoustic_room":
        return room_campaign(job)
    with threadpool_limits(1):
        clean = make_rig(case)
        rig = clean if case.snr is None else clean.with_noise(case.snr, seed=case.index)
        target = target_of(case, clean)
        model = identify(case, rig, ridge)
        timed = TimedRig(rig)
        t0 = time.perf_counter()
        result = dfid.replicate(
            timed, target, methods.build(method, model, **dict(options)), updates + 1
        )
        computing = time.perf_counter() - t0 - timed.seconds
    worst = result.nee_db.max(axis=1)
    held, last = [], worst[0]
    for value, ok in zip(worst, result.accepted, strict=True):
        last = value if ok else last
        held.append(float(last))
    held += [held[-1]] * (updates + 1 - len(held))  # stopped early: the drive stays
    floor = float(np.max(dfid.metrics.nee_db(target - clean.run(result.drive), target)))
    return {
        "case": asdict(case),
        "method": method,
        "held": held,
        "first": float(worst[1]) if worst.size > 1 else None,
        "first_accepted": bool(result.accepted[1]) if worst.size > 1 else None,
        "rejected": int(np.count_nonzero(~result.accepted)),
        "clipped": len(result.clipped),
        "seconds_per_update": computing / max(1, result.runs - 1),
        "clean": floor,
        "status": int(result.status),
    }


def room_campaign(job: tuple) -> dict:
    """One acoustic-room case: the documented chapter-7 workflow (``identify_paths``, then
    ``measured_in_the_loop``), scored by the worst microphone's spectral NEE; the time per
    update includes the room's simulation."""
    from threadpoolctl import threadpool_limits

    from dfid import acoustic, methods

    case, method, options, updates, _ = job
    with threadpool_limits(1):
        room = make_rig(case)
        paths = acoustic.identify_paths(room)
        target = target_of(case, room)
        t0 = time.perf_counter()
        loop = acoustic.measured_in_the_loop(
            room,
            paths.model,
            target,
            methods.build(method, paths.model, **dict(options)),
            updates + 1,
        )
        seconds = time.perf_counter() - t0
    result = loop.replication
    scores = iter(loop.spectral_nee_db.max(axis=1))  # one per accepted run
    held: list[float] = []
    for ok in result.accepted:
        held.append(float(next(scores)) if ok else held[-1])
    held += [held[-1]] * (updates + 1 - len(held))
    return {
        "case": asdict(case),
        "method": method,
        "held": held,
        "first": held[1],
        "first_accepted": bool(result.accepted[1]) if result.runs > 1 else None,
        "rejected": int(np.count_nonzero(~result.accepted)),
        "clipped": len(result.clipped),
        "seconds_per_update": seconds / max(1, result.runs - 1),
        "clean": held[-1],
        "status": int(result.status),
    }


def lms_case(job: tuple) -> dict:
    """One case of the ``lms`` suite."""
    from threadpoolctl import threadpool_limits

    from dfid import benches, ident, signals
    from dfid.exceptions import DivergenceError

    index, passes = job
    rng = np.random.default_rng([99, index])
    name = SISO[index % len(SISO)]
    snr = (None, 60.0, 40.0, 30.0, 20.0)[int(rng.integers(5))]
    mean = float(rng.choice([0.0, -3500.0, -5000.0]))
    rms = float(rng.choice([1700.0, 3000.0]))
    seed = int(rng.integers(10_000))
    burst = (float(rng.uniform(6.0, 12.0)), float(rng.uniform(0.1, 0.5)), float(rng.uniform()))
    event = bool(rng.integers(4) == 0)
    clean = benches.BENCHES[name].make()
    rig = clean if snr is None else clean.with_noise(snr, seed=index)
    fs = rig.fs

    def drive(s: int) -> np.ndarray:
        return signals.taper(signals.white_pink_noise(25.0, fs, rms=rms, seed=s) + mean, fs, 0.5)

    u, held = drive(seed), drive(seed + 1)
    if event:
        gain, seconds, at = burst
        start = 1.0 + at * 22.0  # s, within the drive's 25 s
        span = slice(int(start * fs), int((start + seconds) * fs))
        u[span] = mean + (u[span] - mean) * gain
    warnings.simplefilter("ignore")
    with threadpool_limits(1):
        y, y_held = rig.run(u), clean.run(held)
        out = {"case": (name, snr, mean, rms, event), "passes": passes}
        for label, kw in (("default", {}), ("plain", {"normalized": False, "safety": 0.1})):
            try:
                model = ident.lms(u, y, 1000, fs=fs, passes=passes, score_passes=False, **kw)
                out[label] = float(10 * np.log10(model.nee(held, y_held)[0]))
            except DivergenceError:
                out[label] = float("inf")
    return out


def _median_worst(values: list[float], fmt: str = "{:.1f}") -> str:
    return f"{fmt.format(np.median(values))} / {fmt.format(max(values))}"


def report_methods(results: list[dict], runs: list[int]) -> None:
    heads = " | ".join(f"after {r} (dB)" for r in runs)
    print(f"\n{results[0]['method']}: worst channel's NEE, median / worst over the cases")
    print(
        f"| bench | SNR (dB) | cases | {heads} | first update (dB) | first accepted | rejected "
        "| clipped | clean (dB) | s per update, median |"
    )
    print("|---|---|---|" + "---|" * (len(runs) + 6))

    def group(r: dict) -> tuple[str, str]:
        snr = r["case"]["snr"]
        return r["case"]["bench"], "none" if snr is None else f"{snr:g}"

    grouped = [(r, group(r)) for r in results]
    grouped += [(r, (r["case"]["bench"], "all")) for r in results]

    def rank(snr: str) -> float:  # none first, then the noisier, "all" last
        return -np.inf if snr == "none" else np.inf if snr == "all" else -float(snr)

    keys = sorted({k for _, k in grouped}, key=lambda k: (BENCHES.index(k[0]), rank(k[1])))
    for bench, snr in keys:
        rows = [r for r, k in grouped if k == (bench, snr)]
        at = " | ".join(_median_worst([r["held"][n] for r in rows]) for n in runs)
        first = [r["first"] for r in rows if r["first"] is not None]
        accepted = sum(bool(r["first_accepted"]) for r in rows)
        print(
            f"| {bench} | {snr} | {len(rows)} | {at} | "
            f"{_median_worst(first) if first else '-'} | {accepted}/{len(rows)} | "
            f"{_median_worst([r['rejected'] for r in rows], '{:.0f}')} | "
            f"{_median_worst([r['clipped'] for r in rows], '{:.0f}')} | "
            f"{_median_worst([r['clean'] for r in rows])} | "
            f"{np.median([r['seconds_per_update'] for r in rows]):.2f} |"
        )


def report_lms(results: list[dict]) -> None:
    print(
        "\n| passes | cases (with an event) | default (dB), median / worst | plain LMS at 0.1 "
        "(dB), median / worst | default - plain (dB), worst | diverged: default, plain |"
    )
    print("|---|---|---|---|---|---|")
    for passes in sorted({r["passes"] for r in results}):
        rows = [r for r in results if r["passes"] == passes]
        d = [r["default"] for r in rows]
        p = [r["plain"] for r in rows]
        both = [a - b for a, b in zip(d, p, strict=True) if np.isfinite(a) and np.isfinite(b)]
        events = sum(bool(r["case"][4]) for r in rows)
        print(
            f"| {passes} | {len(rows)} ({events}) | {_median_worst(d)} | {_median_worst(p)} | "
            f"{max(both):+.1f} | {np.isinf(d).sum()}, {np.isinf(p).sum()} |"
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--suite", nargs="+", default=["methods", "lms"], choices=["methods", "lms"]
    )
    parser.add_argument("--benches", nargs="+", default=list(BENCHES), choices=BENCHES)
    parser.add_argument("--methods", nargs="+", default=["newton", "pt"])
    parser.add_argument("--targets", type=int, default=10, help="cases per bench")
    parser.add_argument("--first", type=int, default=0, help="index of the first case")
    parser.add_argument("--runs", type=int, nargs="+", default=[5, 10, 20])
    parser.add_argument("--pt-runs", type=int, nargs="+", default=[10, 20, 50])
    parser.add_argument("--seconds", type=float, default=180.0, help="7-post target length")
    parser.add_argument("--snr", nargs="+", default=["none", "60", "40", "30"])
    parser.add_argument("--passes", type=int, nargs="+", default=[1, 5, 20])
    parser.add_argument(
        "--option",
        action="append",
        default=[],
        metavar="METHOD.KEY=VALUE",
        help="a method option instead of its default, e.g. newton.ridge=1e-6",
    )
    parser.add_argument(
        "--ridge",
        type=lambda v: v if v == "auto" else float(v),
        help="the identification's ridge instead of a campaign's (a number or \"auto\")",
    )
    parser.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--json", help="write every case's row to this file")
    parser.add_argument(
        "--quick", action="store_true", help="1 case per bench, 20 s 7-post targets, 1-2 updates"
    )
    args = parser.parse_args()
    if args.quick:
        args.targets, args.seconds, args.runs, args.pt_runs = 1, 20.0, [1], [2]
        args.passes = [1]
    snrs = tuple(None if s == "none" else float(s) for s in args.snr)
    chosen: dict[str, list] = {m: [] for m in args.methods}
    for text in args.option:
        key, _, value = text.partition("=")
        m, _, name = key.partition(".")
        chosen.setdefault(m, []).append((name, tomllib.loads(f"v = {value}")["v"]))
    ridge = "" if args.ridge is None else f"; identification ridge {args.ridge}"
    print(f"options: {'; '.join(args.option) or 'the defaults'}{ridge}")
    rows: dict[str, list] = {}
    with ProcessPoolExecutor(max_workers=max(1, args.jobs)) as pool:
        if "methods" in args.suite:
            jobs = [
                (
                    draw(b, i, snrs, args.seconds),
                    m,
                    tuple(chosen[m]),
                    max(args.pt_runs if m == "pt" else args.runs),
                    args.ridge,
                )
                for b in args.benches
                for i in range(args.first, args.first + args.targets)
                for m in args.methods
            ]
            rows["methods"] = []
            for r in pool.map(campaign, jobs):
                c = r["case"]
                print(
                    f"{c['bench']:>16} #{c['index']:<2} {r['method']:>6} snr={c['snr']} "
                    f"rev={int(c['reversed'])}: " + " ".join(f"{v:.1f}" for v in r["held"]),
                    flush=True,
                )
                rows["methods"].append(r)
            for m in args.methods:
                report_methods(
                    [r for r in rows["methods"] if r["method"] == m],
                    args.pt_runs if m == "pt" else args.runs,
                )
        if "lms" in args.suite:
            cases = len(SISO) if args.quick else max(args.targets, 4) * 4  # quick: one a bench
            jobs = [(i, p) for p in args.passes for i in range(cases)]
            rows["lms"] = list(pool.map(lms_case, jobs))
            report_lms(rows["lms"])
    if args.json:
        with open(args.json, "w") as f:
            json.dump(rows, f, indent=1)


if __name__ == "__main__":
    main()
