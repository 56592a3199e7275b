"""Fatigue-sensitive editing: what it keeps, how it joins, and the edit list."""

from __future__ import annotations

import json

import numpy as np
import pytest

from dfid import DriveLimits, edit
from dfid.exceptions import DfidError, FileFormatError, ParameterError, ShapeError
from dfid.metrics import pseudo_damage

FS = 500.0


def events_record(seconds: float = 200.0, seed: int = 0) -> tuple[np.ndarray, list]:
    """Three channels of quiet noise with loud events: channels 0 and 1 share six, channel 2
    has three of its own, so the cut must keep their union."""
    rng = np.random.default_rng(seed)
    n = int(seconds * FS)
    x = 0.05 * rng.standard_normal((n, 3))
    events = []
    for c, count in ((None, 6), (2, 3)):
        for start in rng.choice(np.arange(5, seconds - 10, 10.0), count, replace=False):
            a, b = int(start * FS), int((start + 4) * FS)
            burst = rng.standard_normal((b - a, 1)) * np.hanning(b - a)[:, None]
            if c is None:
                x[a:b, :2] += burst * [1.0, 0.7]
            else:
                x[a:b, 2:] += burst
            events.append((a, b))
    return x, events


def test_an_edit_cuts_the_quiet_stretches_and_keeps_the_damage_on_every_channel():
    x, events = events_record()
    e = edit.fatigue_edit(x, FS)
    edited = e.apply(x)
    assert edited.shape == (e.length, 3)
    # Nine 4 s events in 200 s: at least half the record is cut.
    assert e.shortened > 0.5
    for m in edit.EXPONENTS:  # measured independently of the edit's own bookkeeping
        assert np.all(pseudo_damage(edited, m) >= 0.95 * pseudo_damage(x, m))
    assert np.array_equal(edited.max(axis=0), x.max(axis=0))
    assert np.array_equal(edited.min(axis=0), x.min(axis=0))
    for a, b in events:  # every event's loud middle is kept whole
        mid = (a + b) // 2
        assert any(start <= mid - 200 and mid + 200 <= stop for start, stop in e.kept)


def test_the_cut_is_the_same_on_every_channel_and_the_kept_samples_are_the_originals():
    x, _ = events_record(seed=1)
    e = edit.fatigue_edit(x, FS)
    index = np.arange(x.shape[0], dtype=float)
    stamped = e.apply(np.column_stack([index, index]))
    assert np.array_equal(stamped[:, 0], stamped[:, 1])
    edited, at = e.apply(x), 0
    for (start, stop), join in zip(e.kept, (*e.joins, 0), strict=True):
        assert np.array_equal(edited[at : at + stop - start], x[start:stop])
        assert np.array_equal(stamped[at : at + stop - start, 0], index[start:stop])
        at += stop - start + join
    assert at == e.length


def test_each_join_is_the_raised_cosine_crossfade_of_its_gaps_ends():
    x, _ = events_record(seed=2)
    e = edit.fatigue_edit(x, FS)
    edited = e.apply(x)
    assert e.joins
    for i, (a, b) in enumerate(e.joins_at()):
        stop, start, n = e.kept[i][1], e.kept[i + 1][0], e.joins[i]
        w = 0.5 - 0.5 * np.cos(np.pi * np.arange(n) / (n - 1))
        literal = (1 - w)[:, None] * x[stop : stop + n] + w[:, None] * x[start - n : start]
        np.testing.assert_allclose(edited[a:b], literal, rtol=0, atol=1e-15)
        # Continuous with both sides: it starts where the kept stretch went on, and ends
        # where the next one came from.
        assert np.array_equal(edited[a], x[stop]) and np.array_equal(edited[b - 1], x[start - 1])
    assert edit.edit_summary(x, e)["joins_within"]


def test_a_join_that_would_break_the_drives_rate_limit_is_lengthened_or_kept_out():
    x, _ = events_record(seed=3)
    n = x.shape[0]
    # A drive that steps between two levels every 7 s: a 0.25 s crossfade between them is
    # faster than the rate limit allows.
    drive = np.where((np.arange(n) // int(7 * FS)) % 2 == 0, 0.0, 1.0)[:, None]
    drive = np.convolve(drive[:, 0], np.ones(2000) / 2000, mode="same")[:, None]
    limits = DriveLimits(min=-2.0, max=2.0, max_rate=1.5)
    assert not limits.violations(drive, FS)
    free = edit.fatigue_edit(x, FS)
    assert limits.violations(free.apply(drive), FS)  # the test means something
    bound = edit.fatigue_edit(x, FS, drive=drive, limits=limits)
    assert not limits.violations(bound.apply(drive), FS)
    assert bound.shortened > 0.3
    # Over the limits a join is made longer first: a slower fade is a slower drive.
    assert max(bound.joins) > round(edit.JOIN * FS) == max(free.joins)


def test_a_join_no_crossfade_length_mends_takes_more_of_its_gap_not_all_of_it():
    from dfid.edit.fatigue import _envelope_ok, _joined

    # Loud noise in the first and last 20 s; between them a quiet gap whose first and last
    # 1.5 s sit at +3, above anything around: a crossfade of up to 0.8 s made of the gap's
    # ends leaves its neighbours' values, so the stretches must take in the offset.
    rng = np.random.default_rng(0)
    n, w, j = int(60 * FS), int(0.25 * FS), int(0.1 * FS)
    rows = rng.uniform(-1.0, 1.0, (1, n))
    rows[:, int(20 * FS) : int(40 * FS)] = 0.01 * rng.standard_normal(int(20 * FS))
    rows[:, int(20 * FS) : int(21.5 * FS)] = 3.0
    rows[:, int(38.5 * FS) : int(40 * FS)] = 3.0
    chosen = np.zeros(n // w, bool)
    chosen[: int(20 * FS) // w] = chosen[int(40 * FS) // w :] = True
    e, edited = _joined(rows, None, None, FS, chosen, w, j, n, (3.0,), 0.95)
    assert all(_envelope_ok(e, edited))
    # The gap was kept whole before (60 s); now about 40 s and the offsets' 3 s, each side
    # taking 1, 2 then 4 windows (1.75 s). A longer join would blend more of the gap, not
    # less: the join keeps its length (it was made 8 times as long first until 2026-12-25).
    assert e.length <= 40 * FS + 2 * 7 * w + j
    assert e.joins == (j,)
    assert e.kept[0][0] == 0 and e.kept[-1][1] == n


def _literal_cut(cost, must, gap, join):
    """The cheapest cut by trying every one (a gap: a run of dropped windows, at least
    ``gap`` long, each costing ``join``; the record kept beyond both ends)."""
    from dfid.edit.fatigue import _time

    best, choice = np.inf, None
    for bits in range(1 << cost.size):
        keep = (bits >> np.arange(cost.size)) & 1 == 1
        edges = np.diff(np.concatenate([[1], keep.astype(np.int8), [1]]))
        runs = np.flatnonzero(edges == 1) - np.flatnonzero(edges == -1)
        if np.any(keep < must) or np.any(runs < gap):
            continue
        value = cost[keep].sum() + join * runs.size
        if value < best - 1e-12:
            best, choice = value, keep
    assert _time(choice, gap, 0.0) == choice.sum()
    return best, choice


@pytest.mark.parametrize("seed", range(8))
def test_the_cheapest_cut_is_the_cheapest_of_every_cut(seed):
    from dfid import _core

    rng = np.random.default_rng(seed)
    cost = rng.uniform(-1.0, 1.0, 11)
    must = rng.uniform(size=11) > 0.7
    gap, join = int(rng.integers(1, 4)), float(rng.uniform(0.0, 2.0))
    keep = _core.cheapest_cut(cost, must, gap, join)
    best, _ = _literal_cut(cost, must, gap, join)
    edges = np.diff(np.concatenate([[1], keep.astype(np.int8), [1]]))
    assert np.all(keep >= must)
    assert cost[keep].sum() + join * np.count_nonzero(edges == 1) == pytest.approx(best, abs=1e-12)


def test_the_windows_chosen_cost_their_joins_a_block_beats_scattered_windows():
    from dfid.edit.fatigue import _select, _time

    # One constraint over 16 windows: two lone windows of 0.2 and a block of six of 0.1.
    # The LP alone takes the lone ones and a block window (3 windows, but 4 gaps); with each
    # gap costing 2 windows and needing 3, the block's last five are cheapest (window 15, a
    # must, follows them: one gap). The prices alone keep all six: equal windows are kept
    # whole or not at all, and the trim drops the sixth.
    share = np.zeros((16, 1))
    share[[3, 6], 0] = 0.2
    share[9:15, 0] = 0.1
    must = np.zeros(16, bool)
    must[[0, 15]] = True
    keep = _select(share, must, 0.5, 3, 2.0)
    assert share[keep].sum() >= 0.5 - 1e-12 and keep[must].all()
    feasible = [  # the literal search over the goal's cuts
        k
        for bits in range(1 << 16)
        if share[(k := (bits >> np.arange(16)) & 1 == 1)].sum() >= 0.5 - 1e-12 and k[must].all()
    ]
    best = min(_time(k, 3, 2.0) for k in feasible)
    assert _time(keep, 3, 2.0) == best == 9.0
    assert np.array_equal(np.flatnonzero(keep), [0, 10, 11, 12, 13, 14, 15])
    assert _time(_select(share, must, 0.5, 1, 0.0), 1, 0.0) == 5.0  # no joins: 2 lone + 1


def test_the_edit_list_round_trips_and_redoes_the_edit(tmp_path):
    x, _ = events_record(seed=4)
    e = edit.fatigue_edit(x, FS, exponents=(4.0,))
    path = tmp_path / "road.edit.json"
    e.write(path)
    again = edit.Edit.read(path)
    assert again == e
    assert np.array_equal(again.apply(x), e.apply(x))
    listed = json.loads(path.read_text())
    assert listed["kept_seconds"][0] == [e.kept[0][0] / FS, e.kept[0][1] / FS]


@pytest.mark.parametrize(
    "change, match",
    [
        (lambda d: d.update(format="other"), "not a dfid edit list"),
        (lambda d: d.update(version=2), "version"),
        (lambda d: d.update(kept=[[5, 3]]), "damaged"),
        (lambda d: d.update(kept=[[0, 100], [50, 200]], joins=[2]), "damaged"),
        (lambda d: d.update(samples=-1), "damaged"),
        (lambda d: d.update(fs=0.0), "damaged"),
        (lambda d: d.pop("joins"), "damaged"),
        (lambda d: d.update(joins=["__import__('os')"]), "damaged"),
    ],
)
def test_a_damaged_edit_list_is_refused(tmp_path, change, match):
    x, _ = events_record(seed=5)
    path = tmp_path / "e.json"
    edit.fatigue_edit(x, FS).write(path)
    raw = json.loads(path.read_text())
    change(raw)
    path.write_text(json.dumps(raw))
    with pytest.raises(FileFormatError, match=match):
        edit.Edit.read(path)
    path.write_text("{not json")
    with pytest.raises(FileFormatError, match="not JSON"):
        edit.Edit.read(path)


def test_slices_cover_each_join_with_its_margin_in_the_edited_time():
    x, _ = events_record(seed=6)
    e = edit.fatigue_edit(x, FS)
    slices = e.slices(0.5)
    assert all(0 <= lo < hi <= e.length / FS for lo, hi in slices)
    assert all(a[1] < b[0] for a, b in zip(slices, slices[1:], strict=False))  # merged
    for a, b in e.joins_at():
        assert any(lo <= a / FS - 0.5 + 1e-9 or lo == 0 for lo, hi in slices if hi >= b / FS)


def test_a_record_with_no_quiet_stretch_is_kept_nearly_whole_and_a_constant_channel_is_no_trouble():
    rng = np.random.default_rng(7)
    x = np.column_stack([rng.standard_normal(int(60 * FS)), np.full(int(60 * FS), 3.0)])
    with pytest.warns(edit.EditWarning, match="the record is kept whole"):
        e = edit.fatigue_edit(x, FS)  # white noise: no stretch is worth a join
    assert e.shortened == 0 and e.joins == ()
    assert np.all(pseudo_damage(e.apply(x)[:, :1], 3.0) >= 0.95 * pseudo_damage(x[:, :1], 3.0))


def test_bad_arguments_are_refused():
    x, _ = events_record(seconds=100)
    with pytest.raises(ParameterError, match="keep_damage"):
        edit.fatigue_edit(x, FS, keep_damage=1.5)
    with pytest.raises(ParameterError, match="keep_damage"):
        edit.fatigue_edit(x, FS, keep_damage=0.0)
    with pytest.raises(ParameterError, match="too short"):
        edit.fatigue_edit(x[:100], FS)
    with pytest.raises(ParameterError, match="exponent"):
        edit.fatigue_edit(x, FS, exponents=(-1.0,))
    with pytest.raises(ShapeError, match="drive"):
        edit.fatigue_edit(x, FS, drive=np.zeros((10, 1)), limits=DriveLimits(max=1.0))
    bad = x.copy()
    bad[10, 0] = np.nan
    with pytest.raises(DfidError, match="holds nan"):
        edit.fatigue_edit(bad, FS)
    e = edit.fatigue_edit(x, FS)
    with pytest.raises(ShapeError, match="samples"):
        e.apply(x[:-1])


def test_after_an_edit_only_the_joins_are_iterated_and_the_rest_of_the_drive_stays_bit_for_bit():
    import dfid
    from dfid import benches, ident
    from dfid.signals import taper

    rig = benches.random_mimo(3, 3, 6, seed=2)
    rng = np.random.default_rng(8)
    n = int(60 * rig.fs)
    truth = 0.05 * rng.standard_normal((n, 3))
    for start in (5_000, 21_000, 40_000):  # three loud events of 6 s
        truth[start : start + 6000] += rng.standard_normal((6000, 3)) * np.hanning(6000)[:, None]
    truth = taper(truth, rig.fs, 0.5)
    target = rig.run(truth)
    x = taper(rng.standard_normal((20_000, 3)), rig.fs, 0.5)
    model = ident.lstsq(x, rig.run(x), 200, fs=rig.fs)
    full = dfid.replicate(rig, target, dfid.NewtonILC(model), 4)
    full_nee = float(full.nee_db[full.accepted][-1].max())

    e = edit.fatigue_edit(target, rig.fs, drive=full.drive)
    assert e.shortened > 0.5 and e.joins
    short_target, short_drive = e.apply(target), e.apply(full.drive)
    before = float(dfid.metrics.nee_db(short_target - rig.run(short_drive), short_target).max())
    slices = e.slices(margin=200 / rig.fs)  # the model's length either side of each join
    r = dfid.replicate(
        rig, short_target, dfid.NewtonILC(model), 4, drive=short_drive, slices=slices
    )
    after = float(r.nee_db[r.accepted][-1].max())
    assert before > full_nee + 3  # the joins cost something before they are iterated
    assert after <= full_nee + 1.0
    i = np.arange(e.length)
    near = [(i >= np.floor(lo * rig.fs)) & (i <= np.ceil(hi * rig.fs)) for lo, hi in slices]
    outside = ~np.any(near, axis=0)
    assert outside.mean() > 0.3
    assert np.array_equal(r.drive[outside], short_drive[outside])
