"""What dask adds to a sweep: throughput with 1 and 2 local workers on the same 20-point
sweep, and the overhead per point beyond the campaign itself, measured in one run.

The points are the robustness study's kind (Newton ILC, least-squares model, a random lap
target per seed on the mild cubic). The serial reference runs every point in this process
with :func:`dfid.campaign.sweep.run_point`, one thread, as a worker does; a sweep's overhead
per point is its wall time × workers / points minus that reference's mean (cluster start included,
and without it: the points' own wall times against the reference).

    python benches/python/sweep.py            # 20 points, 1 and 2 workers (about 4 min)
    python benches/python/sweep.py --quick    # 4 points: keeps the script alive
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

SWEEP = """
[sweep]
name = "bench"
tol_db = -50.0

[campaign.rig]
bench = "mild_cubic"
[campaign.target]
lap = true
[campaign.method]
name = "newton"
[campaign.run]
iterations = {iterations}

[grid]
"target.seed" = {seeds}
"""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--points", type=int, default=20)
    parser.add_argument("--iterations", type=int, default=6)
    parser.add_argument("--quick", action="store_true", help="4 points of 3 runs")
    args = parser.parse_args()
    if args.quick:
        args.points, args.iterations = 4, 3

    from dfid.campaign import sweep as sweeps

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bench.toml"
        path.write_text(SWEEP.format(iterations=args.iterations, seeds=list(range(args.points))))
        s = sweeps.load(path)
        start = time.perf_counter()
        serial = [
            sweeps.run_point(sweeps.cluster._task(s, p, Path(tmp) / "serial", None))
            for p in s.points
        ]
        serial_wall = time.perf_counter() - start
        per_point = serial_wall / len(s.points)
        rows = [("serial, in this process", 1, serial_wall, 1.0, 0.0, None)]
        for workers in (1, 2):
            start = time.perf_counter()
            done = sweeps.run(s, Path(tmp) / f"w{workers}", workers=workers, progress=False)
            wall = time.perf_counter() - start
            assert all(r["status"] == "finished" for r in done), [r["message"] for r in done]
            for r, ref in zip(done, serial, strict=True):
                assert r["nee_db"] == ref["nee_db"], "a sweep's point differs from its serial run"
            own = statistics.median(float(r["wall_s"]) for r in done)
            overhead = wall * workers / len(s.points) - per_point
            rows.append(
                (
                    f"dask, {workers} local worker(s)",
                    workers,
                    wall,
                    serial_wall / wall,
                    overhead,
                    own - statistics.median(float(r["wall_s"]) for r in serial),
                )
            )
    print(
        f"{len(s.points)} points of {args.iterations} Newton runs on the mild cubic "
        f"(serial: {per_point:.2f} s a point)"
    )
    print()
    print(
        "| run | workers | wall (s) | throughput vs serial | overhead per point (s) | "
        "point's own wall vs serial, median (s) |"
    )
    print("|---|---|---|---|---|---|")
    for label, workers, wall, speed, overhead, own in rows:
        own_cell = "—" if own is None else f"{own:+.2f}"
        print(f"| {label} | {workers} | {wall:.1f} | {speed:.2f}× | {overhead:+.2f} | {own_cell} |")
    two, one = rows[2][2], rows[1][2]
    print()
    print(f"2 workers against 1: {one / two:.2f}× the throughput")


if __name__ == "__main__":
    main()
