"""Plant stepping: microseconds per sample of every bench's Rust plant (one Runge-Kutta step
per sample, kinks located), on its own identification drive, median of repeated runs.

The 7-post car's goal is 1 µs per sample (issue 9): 12 piecewise-linear channels (dampers,
bump stops, tyre lift-off) on 14 states.

    python benches/python/stepping.py [--seconds 180] [--repeats 5] [--quick]
"""

from __future__ import annotations

import argparse

from timing import median_seconds

from dfid import benches


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=180.0)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--quick", action="store_true")
    args = parser.parse_args()
    seconds, repeats = (5.0, 1) if args.quick else (args.seconds, args.repeats)
    print("| bench | states | channels | µs per sample |")
    print("|---|---|---|---|")
    for name, spec in benches.BENCHES.items():
        if name == "random_mimo":  # a family of plants, not one (and discrete: no stepping)
            continue
        rig = spec.make()
        plant = getattr(rig, "plant", None)
        if plant is None:
            continue
        drive = spec.drive(rig, seconds, 1)
        wall = median_seconds(lambda p=plant, d=drive: p.simulate(d), repeats)
        channels = len(plant.channels or ())
        print(
            f"| {name} | {plant.n_states} | {channels} | {1e6 * wall / drive.shape[0]:.3f} |",
            flush=True,
        )


if __name__ == "__main__":
    main()
