"""The simulated acoustic room's speed: one 8.33 s acquisition (100,000 samples at 12 kHz)
through the 2x2 room with its whole chain, beside pyroomacoustics simulating the
propagation alone (direct path, same positions) for the same speaker signals, and the
path-by-path identification with its two 40 s chirps. Medians of repeated runs.

    python benches/python/acoustic_compare.py [--quick]
"""

from __future__ import annotations

import argparse

from timing import median_seconds

from dfid import acoustic
from dfid.daq import LAYOUTS, AcousticRoom


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args()
    k, repeats, chirp = (12_000, 1, 2.0) if args.quick else (100_000, args.repeats, 40.0)
    room = AcousticRoom(seed=0)
    drive = acoustic.ground_truth("speech", 2)[:k]
    rows = [
        ("AcousticRoom.run, 2x2, whole chain", median_seconds(lambda: room.run(drive), repeats))
    ]
    try:
        import pyroomacoustics as pra
    except ImportError:
        pra = None
    if pra is not None:
        lay = LAYOUTS["unshifted"]

        def propagate() -> None:
            shoebox = pra.ShoeBox(list(lay.chamber), fs=int(room.fs), max_order=0)
            for i, s in enumerate(lay.speakers):
                shoebox.add_source(s, signal=drive[:, i])
            shoebox.add_microphone_array(lay.mics.T)
            shoebox.simulate()

        rows.append(
            ("pyroomacoustics simulate, propagation only", median_seconds(propagate, repeats))
        )
    ident = median_seconds(lambda: acoustic.identify_paths(room, seconds=chirp), 1)
    rows.append((f"identify_paths, 2 x {chirp:g} s chirps, least squares", ident))
    print(f"Acoustic room, {k} samples at 12 kHz (medians)")
    print(f"{'step':50s} {'ms':>9s}")
    for name, seconds in rows:
        print(f"{name:50s} {1e3 * seconds:9.1f}")
    if pra is not None:
        print(f"the whole chain takes {rows[0][1] / rows[1][1]:.2f}x pyroomacoustics' propagation")


if __name__ == "__main__":
    main()
