"""The ``edit`` command: a target shortened by what does no fatigue damage."""

from __future__ import annotations

import argparse
from pathlib import Path


def edit_list_path(out: Path) -> Path:
    """Where the edit list of the edited file ``out`` goes: beside it, ``NAME.edit.json``."""
    return out.with_name(out.stem + ".edit.json")


def edit(args: argparse.Namespace) -> int:
    from .. import edit as editing
    from .. import io

    source = Path(args.target)
    history = io.read(source)
    out = Path(args.out) if args.out else source.with_name(source.stem + "-edited" + source.suffix)
    if out.resolve() == source.resolve():
        raise FileExistsError(f"--out {out} is the target itself; name another file")
    result = editing.fatigue_edit(
        history.data,
        history.fs,
        keep_damage=args.keep_damage,
        exponents=args.exponents,
        window=args.window,
        join=args.join,
    )
    summary = editing.edit_summary(
        history.data, result, band=tuple(args.band) if args.band else None
    )
    out.parent.mkdir(parents=True, exist_ok=True)
    io.write(
        out, io.TimeHistory(result.apply(history.data), history.fs, history.names, history.units)
    )
    listed = edit_list_path(out)
    result.write(listed)
    before, after = summary["seconds"]
    print(
        f"{source}: {before:.1f} s -> {after:.1f} s ({summary['shortened']:.1%} cut, "
        f"{summary['joins']} joins of {args.join:g} s)"
    )
    kept = summary["damage_kept"]
    ms = ", ".join(f"{m:g}" for m in result.exponents)
    print(
        f"{'channel':<16} {'damage kept (least over m = ' + ms + ')':>40} "
        f"{'ASD level / shape (dB)':>24}"
    )
    for c, name in enumerate(history.names):
        print(
            f"{name:<16} {kept[c].min():>40.3f} "
            f"{summary['asd_level_db'][c]:>+12.2f} / {summary['asd_shape_db'][c]:.2f}"
        )
    extremes = (
        "every channel's peak and valley kept"
        if summary["extremes_kept"].all()
        else ("some channel's peak or valley was not kept")
    )
    print(f"{extremes}; edited record -> {out}; edit list -> {listed}")
    return 0
