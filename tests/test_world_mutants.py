"""World details the main tests leave open (written to kill mmplan/world.py's mutants).

Surface areas weight where walk nodes are drawn, so a wrong area moves the
roadmap; names appear in messages; surfaces are shared values.
"""

import dataclasses

import numpy as np
import pytest

from mmplan.config import WorldConfig
from mmplan.world import GROUND_SURFACE_ID, World, swept_boxes_collide
from tests.reference_worlds import FOUR_BOXES

WORLD = World(
    WorldConfig.model_validate(
        {
            "bounds": {"min": [0, 0, 0], "max": [20, 10, 8]},
            "boxes": [
                {"center": [5, 5, 1], "size": [2, 2, 2]},
                {"center": [15, 4, 0.5], "size": [4, 3, 1], "walkable": True, "name": "deck"},
            ],
        }
    ),
    0.0,
)


def test_surface_areas_shrink_by_the_margin_on_every_side():
    ground, deck = WORLD.surfaces
    assert ground.area_m2(0.0) == pytest.approx(200.0) and ground.area_m2(1.0) == pytest.approx(18.0 * 8.0)
    assert deck.area_m2(0.0) == pytest.approx(12.0) and deck.area_m2(0.5) == pytest.approx(3.0 * 2.0)
    assert deck.area_m2(1.5) == 0.0 and deck.area_m2(2.5) == 0.0  # nothing left, never negative


def test_surface_names_ids_and_extents():
    ground, deck = WORLD.surfaces
    assert ground.name == "ground" and ground.surface_id == GROUND_SURFACE_ID and ground.box_index is None
    assert deck.name == "platform top of box 1" and deck.surface_id == 1 and deck.box_index == 1
    assert deck.z_m == 1.0 and deck.xy_min == (13.0, 2.5) and deck.xy_max == (17.0, 5.5)
    assert WORLD.box_label(1) == "box 1 (deck)" and WORLD.box_label(0) == "box 0"
    assert WORLD.n_boxes == 2
    with pytest.raises(dataclasses.FrozenInstanceError):
        deck.z_m = 0.0


def test_contains_xy_is_inclusive_at_the_shrunk_edges():
    _, deck = WORLD.surfaces
    assert deck.contains_xy(13.5, 3.0, 0.5) and deck.contains_xy(16.5, 5.0, 0.5)
    assert not deck.contains_xy(13.49, 3.0, 0.5) and not deck.contains_xy(16.51, 3.0, 0.5)
    assert not deck.contains_xy(15.0, 2.99, 0.5) and not deck.contains_xy(15.0, 5.01, 0.5)
    assert WORLD.surface_under(np.array([15.0, 4.0, 1.0 + 5e-7]), 0.5).surface_id == 1  # z within 1e-6 m
    assert WORLD.surface_under(np.array([15.0, 4.0, 1.0 + 5e-6]), 0.5) is None


def test_collides_and_the_cylinder_query_use_the_inflated_boxes():
    import fcl

    inflated = World(WORLD.config, margin_m=0.3)
    probe = lambda x: fcl.CollisionObject(fcl.Sphere(0.1), fcl.Transform(np.array([x, 5.0, 1.0])))  # noqa: E731
    assert WORLD.collides(probe(6.05)) and not WORLD.collides(probe(6.15))
    assert inflated.collides(probe(6.35)) and not inflated.collides(probe(6.45))
    assert WORLD.boxes_overlapping_cylinder([6.2, 5.0], 0.25, 0.0, 0.5) == [0]
    assert WORLD.boxes_overlapping_cylinder([6.3, 5.0], 0.25, 0.0, 0.5) == []
    assert WORLD.boxes_overlapping_cylinder([5.0, 5.0], 0.25, 2.1, 3.0) == []  # above it
    assert inflated.boxes_overlapping_cylinder([5.0, 5.0], 0.25, 2.1, 3.0) == [0]


def test_sweep_in_chunks_gives_the_same_answers():
    rng = np.random.default_rng(3)
    a = rng.uniform([0, 0, 0], [20, 10, 3], (500, 3))
    b = rng.uniform([0, 0, 0], [20, 10, 3], (500, 3))
    whole = swept_boxes_collide(WORLD, a, b, 0.3, 0.2, 0.02, 0.45)
    assert 0.05 < whole.mean() < 0.95
    assert np.array_equal(swept_boxes_collide(WORLD, a, b, 0.3, 0.2, 0.02, 0.45, chunk=7), whole)
    assert swept_boxes_collide(WORLD, a[:0], b[:0], 0.3, 0.2, 0.02, 0.45).shape == (0,)


def test_a_narrow_platform_and_a_world_whose_bounds_do_not_start_at_zero():
    world = World(
        WorldConfig.model_validate(
            {"bounds": {"min": [1, 2, 0.5], "max": [21, 12, 8]}, "boxes": [{"center": [10, 6, 1.5], "size": [2, 6, 2], "walkable": True}]}
        ),
        0.0,
    )
    ground, strip = world.surfaces
    assert ground.xy_min == (1.0, 2.0) and ground.xy_max == (21.0, 12.0) and ground.z_m == 0.5
    assert strip.area_m2(0.7) == pytest.approx(0.6 * 4.6)  # narrow across x, long along y
    assert strip.area_m2(0.0) == pytest.approx(12.0)
    assert world.surface_under(np.array([1.5, 2.5, 0.5]), 0.4).surface_id == GROUND_SURFACE_ID
    assert world.surface_under(np.array([1.3, 2.5, 0.5]), 0.4) is None and world.surface_under(np.array([1.5, 2.3, 0.5]), 0.4) is None


def test_worlds_with_no_box_and_with_one_box():
    import fcl

    empty = World(WorldConfig.model_validate({"bounds": {"min": [0, 0, 0], "max": [5, 5, 5]}}), 0.0)
    probe = fcl.CollisionObject(fcl.Sphere(0.5), fcl.Transform(np.array([2.5, 2.5, 1.0])))
    assert not empty.collides(probe) and empty.boxes_overlapping_cylinder([2.5, 2.5], 1.0, 0.0, 2.0) == []
    one = World(WorldConfig.model_validate({"bounds": {"min": [0, 0, 0], "max": [5, 5, 5]}, "boxes": [{"center": [2.5, 2.5, 1], "size": [1, 1, 2]}]}), 0.0)
    assert one.collides(probe) and one.boxes_overlapping_cylinder([2.5, 2.5], 1.0, 0.0, 2.0) == [0]
    assert one.surface_under(np.array([1.0, 1.0, 1.5e-6]), 0.3) is None  # beyond the 1e-6 m height tolerance


@pytest.mark.parametrize("margin_m", [0.0, 0.25])
def test_the_vectorised_sweeps_agree_with_fcl_on_candidate_edges(margin_m):
    """A smaller twin of the batch-vs-fcl test (60 + 60 nodes): every candidate edge, both modes,
    the batch (through the broad phase) and the one-edge sweep against fcl on the swept hull."""
    from scipy.spatial import cKDTree

    from mmplan.config import RobotConfig
    from mmplan.modes import Mode
    from mmplan.statespaces.robot import RobotShape
    from mmplan.statespaces.sampler import draw_nodes
    from mmplan.statespaces.validity import batch_edge_validity, edge_rejection, transform_clearance

    world = World(FOUR_BOXES, margin_m)
    shape = RobotShape.from_config(RobotConfig())
    both = (Mode.WALK, Mode.FLY)
    nodes = draw_nodes(world, shape, 60, 60, np.random.default_rng(1))
    pairs = cKDTree(nodes.positions_m).query_pairs(4.5, output_type="ndarray")
    walk = nodes.modes == Mode.WALK.index
    can = np.ones(len(nodes), bool)
    can[walk] = transform_clearance(world, shape, nodes.positions_m[walk])
    batch = batch_edge_validity(world, shape, 4.0, both, nodes.positions_m, nodes.modes, nodes.surface_ids, can, pairs)
    assert 0.05 < batch.mean() < 0.95
    ends = [(nodes.positions_m[i], Mode.from_index(nodes.modes[i]), nodes.positions_m[j], Mode.from_index(nodes.modes[j])) for i, j in pairs]
    fcl_answer = [edge_rejection(world, shape, 4.0, both, *e) is None for e in ends]
    assert batch.tolist() == fcl_answer
    one_by_one = [edge_rejection(world, shape, 4.0, both, *e, sweep_with_fcl=False) is None for e in ends[::3]]
    assert one_by_one == fcl_answer[::3]


def test_a_margin_inflates_obstacles_and_rims_walkable_tops():
    m = 0.25
    world = World(WORLD.config, m)
    lo, hi = world.box_center_m - world.box_half_m, world.box_center_m + world.box_half_m
    assert world.n_boxes == 6 and world.box_source.tolist() == [0, 1, 1, 1, 1, 1]
    expected = [
        ((3.75, 3.75, -0.25), (6.25, 6.25, 2.25)),  # the obstacle, inflated on every side
        ((12.75, 2.25, -0.25), (17.25, 5.75, 1.0)),  # the deck: sideways and down, its top kept
        # four rims: the band of width m round the deck's top (13..17 x 2.5..5.5 at z = 1), m high
        ((12.75, 2.25, 1.0), (13.0, 5.75, 1.25)),
        ((17.0, 2.25, 1.0), (17.25, 5.75, 1.25)),
        ((13.0, 2.25, 1.0), (17.0, 2.5, 1.25)),
        ((13.0, 5.5, 1.0), (17.0, 5.75, 1.25)),
    ]
    for i, (want_lo, want_hi) in enumerate(expected):
        assert lo[i] == pytest.approx(want_lo, abs=1e-12) and hi[i] == pytest.approx(want_hi, abs=1e-12), i
    assert world.box_label(3) == "box 1 (deck)" and world.box_label(0) == "box 0"
    # the surfaces keep their true extents
    assert world.surfaces[1].xy_min == (13.0, 2.5) and world.surfaces[1].xy_max == (17.0, 5.5) and world.surfaces[1].z_m == 1.0
    # a small margin rims too; none without a margin
    assert World(WORLD.config, 0.01).n_boxes == 6 and WORLD.n_boxes == 2


def test_walkable_area_and_free_volume_set_the_node_counts():
    # the planner draws walk nodes per m^2 of walkable_area_m2 and fly nodes per m^3 of free_volume_m3
    assert WORLD.walkable_area_m2(0.0) == pytest.approx(200.0 + 12.0 - 4.0 - 12.0)  # both boxes stand on the ground
    assert WORLD.walkable_area_m2(0.5) == pytest.approx(19.0 * 9.0 + 3.0 * 2.0 - 16.0)
    assert WORLD.free_volume_m3() == pytest.approx(20.0 * 10.0 * 8.0 - 8.0 - 12.0)
    world = World(
        WorldConfig.model_validate(
            {
                "bounds": {"min": [1, 1, 0.5], "max": [11, 6, 4.5]},
                "boxes": [
                    {"center": [3, 3, 1.5], "size": [2, 2, 2]},  # bottom on the (raised) ground
                    {"center": [8, 3, 1.5], "size": [2, 2, 0.8]},  # floating 0.6 m above the ground: no footprint
                    {"center": [11, 6, 1.0], "size": [2, 2, 1]},  # a quarter inside the bounds, bottom on the ground
                    {"center": [20, 20, 1.0], "size": [2, 2, 2]},  # outside the bounds, bottom below the ground
                ],
            }
        ),
        0.0,
    )
    # every box reaching down to the ground takes its whole footprint (a cheap, conservative estimate)
    assert world.walkable_area_m2(0.25) == pytest.approx(9.5 * 4.5 - 4.0 - 4.0 - 4.0)
    assert world.free_volume_m3() == pytest.approx(10.0 * 5.0 * 4.0 - 8.0 - 3.2 - 1.0 * 1.0 * 1.0 - 0.0)  # clipped to the bounds
    full = World(WorldConfig.model_validate({"bounds": {"min": [0, 0, 0], "max": [2, 2, 2]}, "boxes": [{"center": [1, 1, 1], "size": [2, 2, 2]}, {"center": [1, 1, 1], "size": [2, 2, 2]}]}), 0.0)
    assert full.walkable_area_m2(0.0) == 0.0 and full.free_volume_m3() == 0.0  # never negative


def test_the_sweep_with_one_box_and_with_one_or_two_edges():
    one = World(WorldConfig.model_validate({"bounds": {"min": [0, 0, 0], "max": [10, 10, 5]}, "boxes": [{"center": [5, 5, 1], "size": [1, 4, 2]}]}), 0.0)
    through, beside = ([2.0, 5.0, 0.0], [8.0, 5.0, 0.0]), ([2.0, 9.0, 0.0], [8.0, 9.0, 0.0])
    for edges, want in (([through], [True]), ([beside], [False]), ([through, through], [True, True]), ([beside, through], [False, True])):
        a, b = np.array([e[0] for e in edges]), np.array([e[1] for e in edges])
        assert swept_boxes_collide(one, a, b, 0.3, 0.2, 0.02, 0.45).tolist() == want, edges


def test_the_broad_phase_with_one_item():
    from mmplan.world import overlapping_pairs

    box_lo, box_hi = np.array([[0.0, 0.0, 0.0], [5.0, 5.0, 0.0]]), np.array([[1.0, 1.0, 1.0], [6.0, 6.0, 1.0]])
    item, box = overlapping_pairs(np.array([[0.5, 0.5, 0.5]]), np.array([[5.5, 5.5, 0.6]]), box_lo, box_hi)
    assert item.tolist() == [0, 0] and sorted(box.tolist()) == [0, 1]
    item, box = overlapping_pairs(np.array([[2.0, 2.0, 0.0]]), np.array([[3.0, 3.0, 1.0]]), box_lo, box_hi)
    assert item.size == 0 and box.size == 0
    # a world of one box: an edge through it must still meet it
    item, box = overlapping_pairs(np.array([[0.5, 0.5, 0.5], [2.0, 2.0, 0.0]]), np.array([[5.5, 5.5, 0.6], [3.0, 3.0, 1.0]]), box_lo[:1], box_hi[:1])
    assert item.tolist() == [0] and box.tolist() == [0]


@pytest.mark.parametrize("n_items", [30, 400])  # 30 x 20 and 400 x 20 item-box pairs
def test_the_broad_phase_reports_positive_overlaps_once_and_nothing_else(n_items):
    from mmplan.world import overlapping_pairs

    rng = np.random.default_rng(7)
    lo = rng.uniform(0, 20, (n_items, 3))
    hi = lo + rng.uniform(0.1, 3, (n_items, 3))
    box_lo = rng.uniform(0, 20, (20, 3))
    box_hi = box_lo + rng.uniform(0.5, 5, (20, 3))
    # item 0 touches box 0 face to face: zero volume, not an overlap
    lo[0], hi[0] = box_hi[0] - [0.0, 0.5, 0.5], box_hi[0] + [1.0, 0.0, 0.0]
    item, box = overlapping_pairs(lo, hi, box_lo, box_hi)
    brute = np.all((lo[:, None] < box_hi[None]) & (hi[:, None] > box_lo[None]), axis=2)
    assert not brute[0, 0] and 3 < np.count_nonzero(brute) < brute.size // 2
    assert len(item) == np.count_nonzero(brute)
    assert set(zip(item.tolist(), box.tolist())) == set(zip(*map(np.ndarray.tolist, np.nonzero(brute))))


def test_the_broad_phase_with_nothing_to_pair():
    from mmplan.world import overlapping_pairs

    some = np.zeros((2, 3)), np.ones((2, 3))
    for args in ((np.zeros((0, 3)), np.zeros((0, 3)), *some), (*some, np.zeros((0, 3)), np.zeros((0, 3)))):
        item, box = overlapping_pairs(*args)
        assert item.shape == (0,) and box.shape == (0,)


def test_an_edge_that_ends_touching_a_face_is_free():
    # the body (half length 0.25 m) ends with its front exactly on the box's face at x = 5.5
    world = World(WorldConfig.model_validate({"bounds": {"min": [0, 0, 0], "max": [10, 10, 5]}, "boxes": [{"center": [6.5, 5, 1], "size": [2, 4, 2]}]}), 0.0)
    a, touch, into = [3.0, 5.0, 0.0], [5.25, 5.0, 0.0], [5.25 + 1e-6, 5.0, 0.0]
    for edges, want in (([(a, touch)], [False]), ([(a, into)], [True]), ([(a, touch), (a, into)], [False, True])):
        got = swept_boxes_collide(world, np.array([e[0] for e in edges]), np.array([e[1] for e in edges]), 0.25, 0.2, 0.02, 0.45)
        assert got.tolist() == want, edges


@pytest.mark.parametrize("z_bottom_m", [0.02, 0.0])  # the body's clearance: the default's, none
@pytest.mark.parametrize("few_boxes", [0, 10**6])  # one edge's broad phase in numpy, or a loop over the boxes
def test_an_edge_a_micrometre_into_a_boxs_top_or_bottom_hits_it_in_every_broad_phase(few_boxes, z_bottom_m, monkeypatch):
    """The broad phase pads the body's bounds (1e-6 m) so that it never drops a box the exact test hits:
    a level flight whose body dips half a micrometre into a box's top, or rises as far into its underside,
    collides whether it is asked alone, in a batch or among a roadmap's points."""
    import mmplan.world
    from mmplan.world import swept_edges_collide

    monkeypatch.setattr(mmplan.world, "_FEW_BOXES", few_boxes)
    world = World(WorldConfig.model_validate({"bounds": {"min": [0, 0, 0], "max": [10, 10, 8]}, "boxes": [{"center": [5, 5, 3], "size": [2, 2, 2]}]}), 0.0)
    height_m, dip_m = 0.3, 0.5e-6
    over = 4.0 - z_bottom_m - dip_m  # the body's bottom half a micrometre below the top at z = 4
    under = 2.0 - z_bottom_m - height_m + dip_m  # its top half a micrometre above the underside at z = 2
    for z, clear in ((over, over + 2 * dip_m), (under, under - 2 * dip_m)):
        a, b = np.array([[3.0, 5.0, z], [3.0, 5.0, clear]]), np.array([[7.0, 5.0, z], [7.0, 5.0, clear]])
        want = [True, False]
        assert swept_boxes_collide(world, a, b, 0.3, 0.3, z_bottom_m, height_m).tolist() == want
        assert [bool(swept_boxes_collide(world, a[i : i + 1], b[i : i + 1], 0.3, 0.3, z_bottom_m, height_m)[0]) for i in range(2)] == want
        points = np.concatenate([a, b])
        assert swept_edges_collide(world, points, [0, 1], [2, 3], 0.3, 0.3, z_bottom_m, height_m).tolist() == want
        assert swept_edges_collide(world, points, [2, 3], [0, 1], 0.3, 0.3, z_bottom_m, height_m).tolist() == want


@pytest.mark.parametrize("few_boxes", [0, 10**6])
def test_a_diagonal_body_a_micrometre_into_a_boxs_side_hits_it_in_every_broad_phase(few_boxes, monkeypatch):
    """Flying at 45 degrees a square body reaches exactly its turn radius ahead in x, the broad phase's
    reach: a body whose corner ends half a micrometre inside a box's side collides, one a micrometre
    short of it does not, in every form of the check."""
    import mmplan.world
    from mmplan.world import swept_edges_collide

    monkeypatch.setattr(mmplan.world, "_FEW_BOXES", few_boxes)
    world = World(WorldConfig.model_validate({"bounds": {"min": [0, 0, 0], "max": [10, 10, 8]}, "boxes": [{"center": [5, 5, 3], "size": [2, 2, 2]}]}), 0.0)
    corner_m = float(np.hypot(0.3, 0.3))
    end_x = [4.0 + 0.5e-6 - corner_m, 4.0 - 0.5e-6 - corner_m]  # the corner's x at the end: into the side at x = 4, short of it
    b = np.array([[x, 5.0, 2.5] for x in end_x])
    a = b - [1.0, 1.0, 0.0]
    want = [True, False]
    assert swept_boxes_collide(world, a, b, 0.3, 0.3, 0.02, 0.3).tolist() == want
    assert [bool(swept_boxes_collide(world, a[i : i + 1], b[i : i + 1], 0.3, 0.3, 0.02, 0.3)[0]) for i in range(2)] == want
    assert swept_edges_collide(world, np.concatenate([a, b]), [0, 1], [2, 3], 0.3, 0.3, 0.02, 0.3).tolist() == want


def test_edges_among_points_in_a_world_of_one_box_of_none_and_one_edge_at_a_time():
    from mmplan.world import swept_edges_collide

    one = World(WorldConfig.model_validate({"bounds": {"min": [0, 0, 0], "max": [10, 10, 5]}, "boxes": [{"center": [5, 5, 1], "size": [1, 4, 2]}]}), 0.0)
    points = np.array([[2.0, 5.0, 0.0], [8.0, 5.0, 0.0], [2.0, 9.0, 0.0], [8.0, 9.0, 0.0]])
    assert swept_edges_collide(one, points, [0, 2], [1, 3], 0.3, 0.2, 0.02, 0.45).tolist() == [True, False]  # its only box
    assert swept_edges_collide(one, points, [0], [1], 0.3, 0.2, 0.02, 0.45).tolist() == [True]  # one edge
    assert swept_edges_collide(one, points, [2], [3], 0.3, 0.2, 0.02, 0.45).tolist() == [False]
    empty = World(WorldConfig.model_validate({"bounds": {"min": [0, 0, 0], "max": [10, 10, 5]}}), 0.0)
    assert swept_edges_collide(empty, points, [0, 2], [1, 3], 0.3, 0.2, 0.02, 0.45).tolist() == [False, False]
