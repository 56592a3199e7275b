"""From a measured 7-post road to a durability programme: edit, re-iterate the joins, play.

1. The "measured" road: the car's 12 responses to a road load with smooth and rough
   stretches (ISO 8608 classes A-D).
2. Its drive iterated by Newton ILC, the way a lab gets the drive for the whole road.
3. `dfid.edit.fatigue_edit`: the road cut by what does no damage (every channel keeping 95 %
   of its pseudo-damage at every Basquin exponent 3-8), the drive cut at the same times,
   then only the joins iterated (`replicate(..., slices=edit.slices(margin))`), the rest of the
   drive bit for bit.
4. The same as a programme (`dfid programme`): its event is the road, edited, with the
   road's drive (`drive = ...`), which the programme cuts by the same edit, iterating only the
   joins; then its repeats played on the rig (`dfid play`): every pass recorded, resumable,
   watched against the first.

    python examples/durability_programme.py [--minutes 3] [--runs 8] [--repeats 20] [--out DIR]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

import dfid
from dfid import benches, cli, edit, ident, io
from dfid import seven_post as car
from dfid.campaign import Session, play, schedule
from dfid.outcome import slice_mask


def worst(rig, target, drive) -> float:
    """The worst channel's NEE (dB) of ``drive`` on ``rig`` against ``target``."""
    return float(dfid.metrics.nee_db(target - rig.run(drive), target).max())


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=float, default=3.0)
    parser.add_argument("--runs", type=int, default=8)
    parser.add_argument("--repeats", type=int, default=20)
    parser.add_argument("--identify", type=float, default=120.0, help="s of identification drive")
    parser.add_argument("--out", type=Path)
    args = parser.parse_args(argv)
    rig = benches.seven_post()
    excite = car.identification_drive(args.identify, seed=1)
    model = ident.lstsq(excite, rig.run(excite), 1000, fs=rig.fs, ridge=1e-4)
    road = car.road_load(60 * args.minutes, seed=31, classes=("A", "B", "C", "D"))
    target = rig.run(road)
    print(f"1. the road: {target.shape[0] / rig.fs:.0f} s, {target.shape[1]} responses")

    start = time.perf_counter()
    full = dfid.replicate(rig, target, dfid.NewtonILC(model), args.runs + 1)
    full_nee = float(full.nee_db[full.accepted][-1].max())
    print(
        f"2. its drive by Newton ILC: worst NEE {full_nee:.1f} dB after {args.runs} updates "
        f"({time.perf_counter() - start:.0f} s)"
    )

    start = time.perf_counter()
    cut = edit.fatigue_edit(target, rig.fs, drive=full.drive, limits=rig.limits)
    summary = edit.edit_summary(target, cut, band=(0.5, 50.0))
    short_target, short_drive = cut.apply(target), cut.apply(full.drive)
    print(
        f"3. edited in {time.perf_counter() - start:.1f} s: {summary['shortened']:.1%} cut, "
        f"{summary['joins']} joins; least damage kept {summary['damage_kept'].min():.3f} "
        f"(m 3-8, every channel); ASD shape within {summary['asd_shape_db'].max():.2f} dB; "
        f"every peak and valley kept: {bool(summary['extremes_kept'].all())}"
    )
    if cut.joins:
        joins_alone(rig, model, cut, short_target, short_drive, args.runs, full_nee)
    else:
        print("   nothing was cut (the road is too short to lose 5 % of its damage): no joins")

    with tempfile.TemporaryDirectory() as tmp:
        folder = args.out or Path(tmp)
        folder.mkdir(parents=True, exist_ok=True)
        names, units = rig.output_names, rig.output_units
        io.write(folder / "road.npz", io.TimeHistory(target, rig.fs, names, units))
        io.write(folder / "drive.npz", io.TimeHistory(full.drive, rig.fs, rig.input_names))
        (folder / "model.npz").write_bytes(model.npz())  # the events' campaigns use it
        (folder / "week.toml").write_text(
            '[programme]\nname = "7-post week"\njoin = 0.5\n'
            'reference = "road.npz"\n'
            f"reference_repeats = {args.repeats}\n"
            '[campaign.rig]\nbench = "seven_post"\n'
            '[campaign.model]\nfile = "model.npz"\n'
            '[campaign.method]\nname = "newton"\n'
            f"[campaign.run]\niterations = {args.runs + 1}\n"
            # The programme edits the road as step 3 did, cuts the road's drive with it
            # and iterates only the joins.
            '[events.road]\ntarget = "road.npz"\nkeep_damage = 0.95\ndrive = "drive.npz"\n'
            f'[[sequence]]\nevent = "road"\nrepeats = {args.repeats}\n'
        )
        out = folder / "week"
        print(f"4. the programme ({args.repeats} passes of the road edited):")
        cli.main(
            ["programme", str(folder / "week.toml"), "--out", str(out), "-q", "--workers", "1"]
        )
        event = schedule.opened(out)["events"]["road"]
        nee = [max(r["metrics"]["nee_db"]) for r in Session.open(out / event["session"]).runs]
        what = "its joins" if cut.joins else "the whole road"
        print(
            f"   its event: the road's drive cut by the same edit at {nee[0]:.1f} dB, {what} "
            f"iterated to {min(nee):.1f} dB"
        )
        done = play.play(out, wait=lambda seconds: None)
        report = play.report(out)
        print(
            f"   played {len(done)} passes; flagged: {sum(bool(e['flags']) for e in done)}; "
            f"report {report}"
        )


def joins_alone(rig, model, cut, target, drive, runs, full_nee) -> None:
    """Iterate only the joins of the cut drive, and print what that gives."""
    before = worst(rig, target, drive)
    slices = cut.slices(edit.join_margin(model.n_taps, rig.fs))  # ± 2 s: the body modes ring
    joined = dfid.replicate(
        rig, target, dfid.NewtonILC(model), runs + 1, drive=drive, slices=slices
    )
    after = float(joined.nee_db[joined.accepted][-1].max())
    mask = slice_mask(slices, cut.length, rig.fs)
    same = bool(np.array_equal(joined.drive[~mask], drive[~mask]))
    print(
        f"   the cut drive: worst NEE {before:.1f} dB; after {runs} updates of the joins "
        f"alone ({mask.mean():.0%} of the record): {after:.1f} dB, against the full "
        f"road's {full_nee:.1f}; outside the joins bit for bit: {same}"
    )


if __name__ == "__main__":
    main()
