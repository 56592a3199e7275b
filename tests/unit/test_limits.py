"""One set of limits: the rig's own, a campaign's and a call's are joined by
``dfid.limits.intersect``, and no drive over any of them reaches a rig."""

from __future__ import annotations

import numpy as np
import pytest

import dfid
from dfid.limits import intersect

FS = 100.0


def test_intersect_takes_the_tighter_bound_of_each_channel():
    rig = dfid.DriveLimits(min=[-1.0, -5.0], max=2.0, max_rate=[10.0, 3.0])
    call = dfid.DriveLimits(min=-2.0, max=[3.0, 1.5], max_rms=0.5)
    both = intersect(rig, call, channels=2)
    np.testing.assert_array_equal(both.min, [-1.0, -2.0])
    np.testing.assert_array_equal(both.max, [2.0, 1.5])
    np.testing.assert_array_equal(both.max_rate, [10.0, 3.0])
    np.testing.assert_array_equal(both.max_rms, [0.5, 0.5])


def test_intersect_of_none_is_none_and_of_one_set_is_that_set():
    only = dfid.DriveLimits(max=1.0)
    assert intersect(None, None, channels=3) is None
    assert intersect(None, only, channels=3) is only
    assert intersect(only, channels=3) is only


def test_intersect_refuses_sets_that_leave_no_room_and_lists_of_another_length():
    with pytest.raises(dfid.ParameterError, match="no room on channel 1"):
        intersect(dfid.DriveLimits(min=[0.0, 2.0]), dfid.DriveLimits(max=[1.0, 1.0]), channels=2)
    with pytest.raises(dfid.ShapeError, match="3 values but the drive has 2"):
        intersect(dfid.DriveLimits(max=1.0), dfid.DriveLimits(max=[1, 2, 3]), channels=2)
    with pytest.raises(dfid.ParameterError, match="DriveLimits"):
        intersect({"max": 1.0}, channels=2)  # type: ignore[arg-type]


class Wild:
    """A method that proposes anything: offsets, steps and noise up to 100x the limits."""

    name = "wild"

    def __init__(self, rng: np.random.Generator, scale: float) -> None:
        self.rng, self.scale, self.history = rng, scale, []

    def start(self, target, fs, mask):
        self.shape = (target.shape[0], 2)

    def update(self, drive, response, error):
        k, m = self.shape
        kind = self.rng.integers(3)
        size = self.scale * 10 ** self.rng.uniform(-1, 2)
        if kind == 0:
            return np.full((k, m), size * self.rng.choice([-1, 1]))
        if kind == 1:
            return np.where(np.arange(k)[:, None] > k // 2, size, -size) * np.ones((1, m))
        return size * self.rng.standard_normal((k, m)) + size * self.rng.uniform(-1, 1)

    def relax(self, factor):
        pass


class Watched(dfid.SimulatedRig):
    """A rig that records whether every drive it is handed keeps every limit set."""

    def __init__(self, plant, sets, limits):
        super().__init__(plant, limits=limits)
        self.sets, self.played = sets, 0

    def run(self, drive):
        for s in self.sets:
            assert not s.violations(drive, self.fs), s.violations(drive, self.fs)
        self.played += 1
        return super().run(drive)


def random_limits(rng: np.random.Generator) -> dfid.DriveLimits | None:
    if rng.uniform() < 0.2:
        return None
    spec = {}
    if rng.uniform() < 0.7:
        spec["max"] = rng.uniform(0.2, 3.0, 2)
    if rng.uniform() < 0.7:
        spec["min"] = -rng.uniform(0.2, 3.0, 2)
    if rng.uniform() < 0.5:
        spec["max_rate"] = rng.uniform(5.0, 200.0, 2)
    if rng.uniform() < 0.3:
        spec["max_rms"] = rng.uniform(0.1, 1.0)
    return dfid.DriveLimits(**spec) if spec else None


@pytest.mark.slow
@pytest.mark.filterwarnings("ignore::dfid.replicate.ClipWarning")
def test_no_drive_over_the_rigs_the_campaigns_or_the_calls_limits_reaches_the_rig():
    """10,000 adversarial proposals (2,000 campaigns of 5 updates) on a rig with its own
    limits, a campaign's [limits] and a call's: each is clipped within all three, or refused
    before the rig sees it."""
    rng = np.random.default_rng(2027)
    plant = dfid.plants.Plant.discrete(
        0.5 * np.eye(2), np.eye(2), [[1.0, 0.2], [0.1, 1.0]], np.eye(2), fs=FS
    )
    target = np.sin(np.arange(64)[:, None] / 5.0) * np.ones((1, 2))
    proposals = refused = 0
    for _ in range(2000):
        own, campaign, call = (random_limits(rng) for _ in range(3))
        sets = [s for s in (own, campaign, call) if s is not None]
        rig = Watched(plant, sets, own)
        try:
            joined = intersect(campaign, call, channels=2)
            result = dfid.replicate(rig, target, Wild(rng, 3.0), 6, limits=joined, relax=False)
        except dfid.DriveLimitError:
            refused += 1
            continue
        except dfid.ParameterError as exc:  # disjoint sets: nothing could be played
            assert "no room" in str(exc)
            refused += 1
            continue
        proposals += rig.played - 1
        assert rig.played == len(result.nee_db)
    assert proposals >= 10_000


def test_a_slice_whose_edge_breaks_a_limit_is_shortened_alone(monkeypatch):
    # Two slices of a drive resting at 0: the first proposes a jump at its edge far over the
    # rate limit, the second a change within every limit. Only the first is held back; the
    # second keeps its whole change (one factor for all slices froze every slice of an
    # edited 20-minute road whenever one of its 194 joins broke a limit).
    from dfid import limits as lim

    monkeypatch.setattr(lim, "CLIP_PASSES", 0)  # straight to the shortening
    fs, n = 100.0, 1000
    base = np.zeros((n, 1))
    mask = np.zeros(n, bool)
    mask[100:200] = mask[600:700] = True
    drive = base.copy()
    drive[100:200] = 5.0  # a step of 5 in one sample at the edge: 500 /s
    drive[600:700, 0] = 0.5 * np.sin(np.pi * np.arange(100) / 100)  # at most 1.6 /s
    limits = dfid.DriveLimits(min=-10.0, max=10.0, max_rate=50.0)
    out = lim.within_slices(drive, base, mask, limits, fs)
    assert not limits.violations(out, fs)
    np.testing.assert_array_equal(out[~mask], base[~mask])
    np.testing.assert_array_equal(out[600:700], drive[600:700])
    share = out[150, 0] / 5.0
    assert 0.05 < share < 0.11  # 0.5 per sample at most: a tenth of the step
    np.testing.assert_allclose(out[100:200], share * drive[100:200])


def test_an_rms_limit_shortens_every_slice_together():
    from dfid import limits as lim

    fs, n = 100.0, 1000
    base = np.zeros((n, 1))
    mask = np.zeros(n, bool)
    mask[100:300] = mask[600:800] = True
    drive = base.copy()
    drive[mask, 0] = np.sin(np.linspace(0, 20 * np.pi, mask.sum()))
    limits = dfid.DriveLimits(max_rms=0.2)
    out = lim.within_slices(drive, base, mask, limits, fs)
    assert not limits.violations(out, fs)
    np.testing.assert_array_equal(out[~mask], base[~mask])
    ratio = out[mask, 0][drive[mask, 0] != 0] / drive[mask, 0][drive[mask, 0] != 0]
    np.testing.assert_allclose(ratio, ratio[0])  # one factor, both slices
