"""Walking per surface (costs.surfaces) against independent references (written to kill its mutants).

The region under a point is the ROM's ground model's (``mmplan.world.region_under``), sampled
densely along each segment; whether a segment comes near an unwalkable region is decided by
orientation tests against the region's sides, not by clipping.
"""

from __future__ import annotations

import dataclasses
import math
from collections import defaultdict

import numpy as np
import pytest

from mmplan.config import CostConfig
from mmplan.costs.energy import EnergyModel
from mmplan.costs.surfaces import ABOVE_M, cheapest_walk_factor, path_time_s, unwalkable_near, walk_factor, walk_factors, walk_pieces
from mmplan.modes import Mode
from mmplan.world import FrictionRegion, region_under

W, F = Mode.WALK.index, Mode.FLY.index


def _region(name, z, lo, hi, factor=1.0):
    return FrictionRegion(name, z, lo, hi, 0.5, 0.4, math.isfinite(factor), factor)


# the ground, a wet patch with a slower one inside it (later wins at equal height), ice, and a
# platform top 1 m up that overlaps the wet patch (a walk at z = 1 is on the platform, at z = 0 under it)
REGIONS = (
    _region("ground", 0.0, (0.0, 0.0), (20.0, 20.0)),
    _region("wet", 0.0, (4.0, 2.0), (9.0, 12.0), 1.6),
    _region("wetter", 0.0, (5.0, 4.0), (7.0, 6.0), 2.5),
    _region("ice", 0.0, (12.0, 0.0), (13.0, 20.0), math.inf),
    _region("platform", 1.0, (8.0, 8.0), (11.0, 11.0), 1.2),
    _region("lake", 1.0, (14.0, 14.0), (16.0, 16.0), math.inf),  # unwalkable at the platform's height
)


def _sampled_lengths(regions, a, b, n=4000):
    """Length over each region (index; -1 for none) from the region under n midpoints."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    step = float(np.linalg.norm(b - a)) / n
    out = defaultdict(float)
    for t in (np.arange(n) + 0.5) / n:
        p = a + t * (b - a)
        r = region_under(regions, p[0], p[1], p[2], ABOVE_M)
        out[-1 if r is None else next(k for k, q in enumerate(regions) if q is r)] += step
    return out, step


def _segments(seed, n):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        z = float(rng.choice([0.0, 1.0]))
        a, b = rng.uniform(-1.0, 21.0, 2), rng.uniform(-1.0, 21.0, 2)
        if rng.uniform() < 0.3:  # axis-parallel: one coordinate never changes
            k = int(rng.integers(2))
            b[k] = a[k]
        yield np.array([a[0], a[1], z]), np.array([b[0], b[1], z])


@pytest.mark.parametrize("seed", range(3))
def test_walk_pieces_are_the_regions_under_the_segment(seed):
    for a, b in _segments(seed, 40):
        pieces = walk_pieces(REGIONS, a, b)
        assert sum(d for _, d in pieces) == pytest.approx(float(np.linalg.norm(b - a)), rel=1e-12, abs=1e-12)
        assert all(k != q for (k, _), (q, _) in zip(pieces[:-1], pieces[1:]))  # consecutive pieces are merged
        reference, step = _sampled_lengths(REGIONS, a, b)
        got = defaultdict(float)
        for k, d in pieces:
            got[k] += d
        for k in set(got) | set(reference):
            assert got[k] == pytest.approx(reference[k], abs=2.5 * step * len(pieces)), (a, b, REGIONS[k].name if k >= 0 else None)
        finite = all(math.isfinite(REGIONS[k].speed_factor) for k, d in pieces if k >= 0 and d > 0)
        expected = sum(d * (REGIONS[k].speed_factor if k >= 0 else 1.0) for k, d in reference.items()) / float(np.linalg.norm(b - a))
        if finite:
            assert walk_factor(REGIONS, a, b) == pytest.approx(expected, abs=2.5 * step * len(pieces) * 2.5)
        else:
            assert math.isinf(walk_factor(REGIONS, a, b))


def test_hand_pieces_at_both_heights():
    # along y = 5 at the ground: ground, wet, wetter, wet, ground, ice, ground
    pieces = walk_pieces(REGIONS, [1.0, 5.0, 0.0], [15.0, 5.0, 0.0])
    assert [(REGIONS[k].name, round(d, 12)) for k, d in pieces] == [
        ("ground", 3.0), ("wet", 1.0), ("wetter", 2.0), ("wet", 2.0), ("ground", 3.0), ("ice", 1.0), ("ground", 2.0)]
    pieces = walk_pieces(REGIONS, [6.0, 9.0, 1.0], [12.0, 9.0, 1.0])
    # at z = 1: the wet patch (1 m below, the later of the two ground-level regions), the platform, the ground
    assert [(REGIONS[k].name, round(d, 12)) for k, d in pieces] == [("wet", 2.0), ("platform", 3.0), ("ground", 1.0)]
    # the same line 4 cm above the ground still stands on it, 6 cm above a region it does not
    assert walk_pieces(REGIONS, [9.5, 9.0, 0.96], [10.5, 9.0, 0.96])[0][0] == 4
    assert walk_pieces(REGIONS, [9.5, 9.0, 0.94], [10.5, 9.0, 0.94])[0][0] == 0


def test_walking_time_factor_of_a_state_and_without_regions():
    assert walk_factor((), [1, 2, 0], [5, 6, 0]) == 1.0
    assert walk_factor(REGIONS, [6.0, 5.0, 0.0], [6.0, 5.0, 0.0]) == 2.5  # a state: the region it stands on
    assert walk_factor(REGIONS, [9.0, 9.0, 1.0], [9.0, 9.0, 1.0]) == 1.2
    assert walk_factor(REGIONS, [25.0, 5.0, 0.0], [25.0, 5.0, 0.0]) == 1.0  # outside every region
    assert walk_factor(REGIONS, [25.0, 5.0, 0.0], [27.0, 5.0, 0.0]) == 1.0
    assert walk_factor(REGIONS, [1.0, 5.0, 0.0], [9.0, 5.0, 0.0]) == pytest.approx((3 + 1.6 + 2 * 2.5 + 2 * 1.6) / 8)


def test_vectorised_factors_are_the_factor_of_each_edge():
    a = np.array([[1.0, 5.0, 0.0], [6.0, 9.0, 1.0], [6.0, 5.0, 0.0], [2.0, 3.0, 0.0]])
    b = np.array([[9.0, 5.0, 0.0], [12.0, 9.0, 1.0], [6.0, 5.0, 0.0], [2.0, 19.0, 0.0]])
    assert walk_factors(REGIONS, a, b).tolist() == pytest.approx([walk_factor(REGIONS, p, q) for p, q in zip(a, b)])
    plain = tuple(_region(f"r{k}", 0.0, (k, 0.0), (k + 1.0, 1.0)) for k in range(3))
    assert walk_factors(plain, a, b).tolist() == [1.0] * 4
    assert walk_factors((), a, b).tolist() == [1.0] * 4
    assert walk_factors(REGIONS, a[0], b[0]).tolist() == pytest.approx([walk_factor(REGIONS, a[0], b[0])])  # one edge as (3,)


def test_the_heuristics_walk_factor_is_the_cheapest_walkable_region():
    assert cheapest_walk_factor(REGIONS) == 1.0
    assert cheapest_walk_factor(REGIONS[1:]) == 1.2
    assert cheapest_walk_factor(REGIONS[2:4]) == 2.5  # the ice is not walkable at all
    assert cheapest_walk_factor((REGIONS[3],)) == 1.0 and cheapest_walk_factor(()) == 1.0


def _orient(p, q, r):
    return (q[0] - p[0]) * (r[1] - p[1]) - (q[1] - p[1]) * (r[0] - p[0])


def _on(p, q, r):
    return min(p[0], q[0]) <= r[0] <= max(p[0], q[0]) and min(p[1], q[1]) <= r[1] <= max(p[1], q[1])


def _cross(p1, p2, q1, q2):
    d1, d2, d3, d4 = _orient(q1, q2, p1), _orient(q1, q2, p2), _orient(p1, p2, q1), _orient(p1, p2, q2)
    if ((d1 > 0 and d2 < 0) or (d1 < 0 and d2 > 0)) and ((d3 > 0 and d4 < 0) or (d3 < 0 and d4 > 0)):
        return True
    return (d1 == 0 and _on(q1, q2, p1)) or (d2 == 0 and _on(q1, q2, p2)) or (d3 == 0 and _on(p1, p2, q1)) or (d4 == 0 and _on(p1, p2, q2))


def _meets(a, b, lo, hi):
    """The segment a-b meets the closed rectangle [lo, hi]: an end inside, or a side crossed."""
    inside = lambda p: lo[0] <= p[0] <= hi[0] and lo[1] <= p[1] <= hi[1]  # noqa: E731
    if inside(a) or inside(b):
        return True
    c = [(lo[0], lo[1]), (hi[0], lo[1]), (hi[0], hi[1]), (lo[0], hi[1])]
    return any(_cross(a, b, c[k], c[(k + 1) % 4]) for k in range(4))


def _near_reference(regions, a, b, margin):
    for r in regions:
        if r.walkable or abs(r.z_m - a[2]) > ABOVE_M:
            continue
        if _meets(a, b, (r.xy_min[0] - margin, r.xy_min[1] - margin), (r.xy_max[0] + margin, r.xy_max[1] + margin)):
            return r.name
    return None


@pytest.mark.parametrize("seed", range(2))
def test_a_walk_near_an_unwalkable_region_is_named(seed):
    rng = np.random.default_rng(10 + seed)
    segs = list(_segments(seed, 150))
    # and short ones around the ice's and the lake's sides and corners
    for _ in range(150):
        c = rng.choice([[12.0, 5.0], [13.0, 5.0], [14.0, 14.0], [16.0, 15.0], [13.0, 0.0]])
        z = float(rng.choice([0.0, 1.0, 0.97]))
        a = np.r_[c + rng.uniform(-0.8, 0.8, 2), z]
        b = a.copy() if rng.uniform() < 0.2 else np.r_[c + rng.uniform(-0.8, 0.8, 2), z]
        segs.append((a, b))
    hits = 0
    for a, b in segs:
        margin = float(rng.choice([0.0, 0.25, 0.4]))
        got = unwalkable_near(REGIONS, a, b, margin)
        assert got == _near_reference(REGIONS, a, b, margin), (a, b, margin)
        hits += got is not None
    assert 50 < hits < len(segs) - 50  # both answers are exercised


def test_touching_an_unwalkable_region_at_the_margin_counts():
    # the ice spans x in [12, 13]: a walk ending exactly 0.25 m before it, along it, or through a corner
    assert unwalkable_near(REGIONS, [11.0, 5.0, 0.0], [11.75, 5.0, 0.0], 0.25) == "ice"
    assert unwalkable_near(REGIONS, [11.0, 5.0, 0.0], [11.7499, 5.0, 0.0], 0.25) is None
    assert unwalkable_near(REGIONS, [11.75, 1.0, 0.0], [11.75, 9.0, 0.0], 0.25) == "ice"
    assert unwalkable_near(REGIONS, [11.74, 1.0, 0.0], [11.74, 9.0, 0.0], 0.25) is None
    assert unwalkable_near(REGIONS, [13.6, 15.0, 1.0], [14.6, 13.0, 1.0], 0.0) == "lake"  # cuts the lake's corner
    assert unwalkable_near(REGIONS, [13.4, 15.0, 1.0], [14.4, 13.0, 1.0], 0.0) is None  # passes it by
    assert unwalkable_near(REGIONS, [15.0, 15.0, 0.0], [15.0, 15.0, 0.0], 0.0) is None  # the lake is 1 m up
    assert unwalkable_near(REGIONS, [15.0, 15.0, 0.96], [15.0, 15.0, 0.96], 0.0) == "lake"  # within ABOVE_M of its height
    assert unwalkable_near(REGIONS, [15.0, 15.0, 0.9], [15.0, 15.0, 0.9], 0.0) is None
    assert unwalkable_near(REGIONS, [1.0, 1.0, 0.0], [3.0, 1.0, 0.0], 30.0) == "ice"  # the first unwalkable one in order


def test_walking_and_transformation_times_of_a_path():
    model = dataclasses.replace(EnergyModel.from_config(CostConfig(walk_speed_mps=0.4, transition_time_s=3.0)), walk_regions=REGIONS)
    p = np.array([[1.0, 5.0, 0.0], [9.0, 5.0, 0.0], [9.0, 9.0, 1.0], [10.0, 9.0, 1.0], [10.0, 10.0, 1.0], [18.0, 18.0, 3.0]])
    m = np.array([W, W, F, W, W, F])
    walk_s, change_s = path_time_s(model, p, m)
    walked = 8.0 * (3 + 1.6 + 2 * 2.5 + 2 * 1.6) / 8 + 1.0 * 1.2  # then 1 m on the platform; the flights are not walked
    assert walk_s == pytest.approx(walked / 0.4) and change_s == pytest.approx(3 * 3.0)
    assert path_time_s(model, p[:1], m[:1]) == (0.0, 0.0)
    assert path_time_s(model, p[2:4], m[2:4]) == pytest.approx((0.0, 3.0))  # a landing edge flies, and transforms once
    assert path_time_s(model, p[:2], m[:2]) == pytest.approx((8.0 * (3 + 1.6 + 2 * 2.5 + 2 * 1.6) / 8 / 0.4, 0.0))  # one walk edge


def test_the_heuristic_walks_at_the_cheapest_surfaces_price_and_is_tight_there():
    """With no surface walked faster than the platform's 1.2, a straight walk across the platform
    costs exactly the heuristic: c_w times 1.2 times the distance (and nothing cheaper is possible)."""
    from mmplan.costs.energy import edge_energy_J, heuristic_J

    model = dataclasses.replace(EnergyModel.from_config(CostConfig()), walk_regions=REGIONS[1:])
    assert 1.2 * model.walk_J_per_m < model.fly_J_per_m
    a, b = np.array([8.5, 9.0, 1.0]), np.array([10.5, 10.0, 1.0])
    walk = edge_energy_J(model, a, W, b, W)
    assert walk == pytest.approx(model.walk_J_per_m * 1.2 * math.hypot(2.0, 1.0), rel=1e-12)
    assert heuristic_J(model, a, W, b, W) == pytest.approx(walk, rel=1e-12)


def test_a_walk_along_a_regions_side_is_on_it_and_a_metre_long_one_is_split_too():
    """Regions are closed rectangles (as the ROM's ``region_under``): a walk exactly along a side of the
    wet patch walks on it.  And a crossing is found whatever the edge's length (here exactly 1 m in x)."""
    wet = 1
    for a, b in (([4.0, 3.0, 0.0], [4.0, 8.0, 0.0]), ([9.0, 3.0, 0.0], [9.0, 7.0, 0.0]), ([7.5, 2.0, 0.0], [8.5, 2.0, 0.0]), ([7.5, 12.0, 0.0], [8.0, 12.0, 0.0])):
        assert [k for k, _ in walk_pieces(REGIONS, a, b)] == [wet], (a, b)
        assert region_under(REGIONS, *a).name == "wet"
    pieces = walk_pieces(REGIONS, [11.5, 5.0, 0.0], [12.5, 5.0, 0.0])
    assert [(REGIONS[k].name, round(d, 12)) for k, d in pieces] == [("ground", 0.5), ("ice", 0.5)]
    pieces = walk_pieces(REGIONS, [3.5, 1.5, 0.0], [3.5 + 1.0, 1.5 + 1.0, 0.0])  # enters the wet patch's corner
    assert [(REGIONS[k].name, round(d, 9)) for k, d in pieces] == [("ground", round(0.5 * math.sqrt(2), 9)), ("wet", round(0.5 * math.sqrt(2), 9))]


def test_a_slow_ground_is_priced_like_any_other_surface():
    """The ground is region 0 (``walk_regions`` lists it first); its own friction can slow the trot too."""
    wet_ground = (_region("ground", 0.0, (0.0, 0.0), (20.0, 20.0), 1.8), *REGIONS[1:])
    assert walk_factor(wet_ground, [1.0, 15.0, 0.0], [3.0, 15.0, 0.0]) == pytest.approx(1.8)
    assert walk_factor(wet_ground, [1.0, 15.0, 0.0], [1.0, 15.0, 0.0]) == 1.8  # standing on it
    assert walk_factor(wet_ground, [1.0, 5.0, 0.0], [9.0, 5.0, 0.0]) == pytest.approx((3 * 1.8 + 1.6 + 2 * 2.5 + 2 * 1.6) / 8)
    assert cheapest_walk_factor(wet_ground) == 1.2
    a, b = np.array([[1.0, 15.0, 0.0], [1.0, 5.0, 0.0]]), np.array([[3.0, 15.0, 0.0], [9.0, 5.0, 0.0]])
    assert walk_factors(wet_ground, a, b).tolist() == pytest.approx([1.8, (3 * 1.8 + 1.6 + 2 * 2.5 + 2 * 1.6) / 8])  # the roadmap's weights
    everywhere_slow = tuple(_region(f"r{k}", 0.0, (5.0 * k, 0.0), (5.0 * k + 5.0, 20.0), 2.0) for k in range(4))
    assert walk_factors(everywhere_slow, a, b).tolist() == [2.0, 2.0]
