import numpy as np
import pytest

from mmplan.config import WorldConfig
from mmplan.world import GROUND_SURFACE_ID, World, swept_boxes_collide

WORLD = WorldConfig.model_validate(
    {
        "bounds": {"min": [0, 0, 0], "max": [20, 20, 8]},
        "boxes": [
            {"center": [10, 10, 2], "size": [1, 12, 4]},
            {"center": [17, 17, 1], "size": [4, 4, 2], "walkable": True},
            {"center": [5, 15, 5], "size": [2, 2, 1]},
        ],
    }
)


def test_surfaces_are_ground_and_platform_tops():
    w = World(WORLD, 0.0)
    assert [s.surface_id for s in w.surfaces] == [GROUND_SURFACE_ID, 1]
    top = w.surfaces[1]
    assert top.z_m == 2.0 and top.xy_min == (15.0, 15.0) and top.xy_max == (19.0, 19.0)
    assert w.surface_under(np.array([17, 17, 2.0]), margin_m=0.3).surface_id == 1
    assert w.surface_under(np.array([15.1, 17, 2.0]), margin_m=0.3) is None
    assert w.surface_under(np.array([3, 3, 0.0]), margin_m=0.3).surface_id == GROUND_SURFACE_ID
    assert w.surface_under(np.array([3, 3, 0.5]), margin_m=0.3) is None


def test_sweep_cases_by_hand():
    w = World(WORLD, 0.0)
    a = np.array([[2, 10, 0], [2, 10, 5], [2, 2, 0], [10, 3.9, 0], [10, 3.7, 0], [5, 12, 4.0], [5, 12, 4.0]])
    b = np.array([[18, 10, 0], [18, 10, 5], [2, 18, 0], [10, 3.9, 3], [10, 3.7, 3], [5, 18, 4.0], [5, 18, 3.4]])
    # walking box 0.6 x 0.4 x 0.45 with 0.02 m clearance
    hit = swept_boxes_collide(w, a, b, 0.3, 0.2, 0.02, 0.45)
    # through the wall; over it; along the free side; vertical within 0.2 m of the wall's face, then 0.3 m
    # from it; under the floating box (body top 4.47 m < its bottom 4.5 m), level and descending
    assert hit.tolist() == [True, False, False, True, False, False, False]
    # a 0.6 m tall body reaches the floating box when level, and passes under it while descending 0.6 m
    hit_tall = swept_boxes_collide(w, a[5:], b[5:], 0.3, 0.2, 0.02, 0.6)
    assert hit_tall.tolist() == [True, False]


def test_touching_is_not_a_collision():
    w = World(WORLD, 0.0)
    # body bottom exactly on the platform top
    a = np.array([[16, 16, 2.0]])
    b = np.array([[18, 18, 2.0]])
    assert not swept_boxes_collide(w, a, b, 0.3, 0.2, 0.0, 0.45)[0]
    assert swept_boxes_collide(w, a - [0, 0, 0.01], b - [0, 0, 0.01], 0.3, 0.2, 0.0, 0.45)[0]


def test_boxes_overlapping_a_cylinder_are_named():
    w = World(WORLD, 0.0)
    assert w.boxes_overlapping_cylinder([10.8, 10], 0.35, 0.0, 0.5) == [0]
    assert w.boxes_overlapping_cylinder([11.0, 10], 0.45, 0.0, 0.5) == []
    assert w.boxes_overlapping_cylinder([5, 15], 0.3, 4.0, 4.6) == [2]
    assert w.box_label(2) == "box 2"


def test_world_without_boxes_never_collides():
    w = World(WorldConfig.model_validate({"bounds": {"min": [0, 0, 0], "max": [5, 5, 5]}}), 0.0)
    assert not swept_boxes_collide(w, np.zeros((3, 3)), np.ones((3, 3)), 0.3, 0.2, 0.0, 0.5).any()
    assert len(w.surfaces) == 1


def test_safety_margin_inflates_obstacles_but_not_walkable_tops():
    w = World(WORLD, margin_m=0.2)
    lo, hi = w.box_center_m - w.box_half_m, w.box_center_m + w.box_half_m
    assert np.allclose(lo[0], [9.3, 3.8, -0.2]) and np.allclose(hi[0], [10.7, 16.2, 4.2])  # obstacle: every side
    assert np.allclose(lo[1], [14.8, 14.8, -0.2]) and np.allclose(hi[1], [19.2, 19.2, 2.0])  # platform: top stays
    assert w.surfaces[1].z_m == 2.0 and w.surfaces[1].xy_min == (15.0, 15.0)  # surfaces keep true extents
    # a path that grazes the wall's top by 0.1 m is fine without a margin and rejected with it
    a, b = np.array([[8.0, 10, 3.98]]), np.array([[12.0, 10, 3.98]])
    assert not swept_boxes_collide(World(WORLD, 0.0), a, b, 0.45, 0.45, 0.02, 0.3)[0]
    assert swept_boxes_collide(w, a, b, 0.45, 0.45, 0.02, 0.3)[0]


def test_broad_phase_finds_every_overlapping_pair_once():
    from mmplan.world import overlapping_pairs

    rng = np.random.default_rng(4)
    lo = rng.uniform(0, 50, (3000, 3))
    hi = lo + rng.uniform(0, 5, (3000, 3))
    box_lo = rng.uniform(0, 50, (80, 3))
    box_hi = box_lo + rng.uniform(0.1, 8, (80, 3))
    item, box = overlapping_pairs(lo, hi, box_lo, box_hi)
    brute = np.all((lo[:, None] < box_hi[None]) & (hi[:, None] > box_lo[None]), axis=2)
    assert len(item) == np.count_nonzero(brute) > 100  # each pair once
    assert set(zip(item.tolist(), box.tolist())) == set(zip(*map(np.ndarray.tolist, np.nonzero(brute))))


@pytest.mark.parametrize("few_boxes", [0, 10**6])  # one edge's broad phase in numpy, or a loop over the boxes
def test_one_edge_at_a_time_gives_the_batch_answers(few_boxes, monkeypatch):
    import mmplan.world

    monkeypatch.setattr(mmplan.world, "_FEW_BOXES", few_boxes)
    rng = np.random.default_rng(1)
    boxes = [{"center": list(rng.uniform(0, 20, 3)), "size": list(rng.uniform(0.5, 4, 3)), "walkable": bool(rng.uniform() < 0.3)} for _ in range(30)]
    w = World(WorldConfig.model_validate({"bounds": {"min": [0, 0, 0], "max": [20, 20, 8]}, "boxes": boxes}), 0.25)
    a = rng.uniform(0, 20, (3000, 3))
    b = a + rng.normal(0, 2, (3000, 3))
    b[::7, :2] = a[::7, :2]  # vertical edges
    b[::11, 2] = a[::11, 2]  # level edges
    batch = swept_boxes_collide(w, a, b, 0.45, 0.45, 0.02, 0.3)
    one = [swept_boxes_collide(w, a[i : i + 1], b[i : i + 1], 0.45, 0.45, 0.02, 0.3)[0] for i in range(len(a))]
    assert 0.05 < batch.mean() < 0.95 and batch.tolist() == one


def test_edges_among_points_give_the_answers_of_their_end_points():
    """swept_edges_collide (each point's place among the box bounds searched once) answers as
    swept_boxes_collide on the gathered ends: edges between points, both ways round, repeated,
    vertical, level and of zero length, with bounds that touch a box's to the last bit."""
    from mmplan.world import swept_edges_collide

    rng = np.random.default_rng(2)
    boxes = [{"center": list(rng.uniform(0, 20, 3)), "size": list(rng.uniform(0.5, 4, 3)), "walkable": bool(rng.uniform() < 0.3)} for _ in range(70)]
    w = World(WorldConfig.model_validate({"bounds": {"min": [0, 0, 0], "max": [20, 20, 8]}, "boxes": boxes}), 0.25)
    p = rng.uniform(0, 20, (400, 3))
    p[::9, :2] = p[1::9, :2][: len(p[::9])]  # vertical edges between neighbours
    p[::13, 2] = 0.0  # on the ground
    reach = float(np.hypot(0.45, 0.45)) + 1e-6
    p[5] = w.box_center_m[0] + w.box_half_m[0] + [reach, 0.0, 0.0]  # bounds exactly at a box's
    ia, ib = rng.integers(0, len(p), 20000), rng.integers(0, len(p), 20000)
    ia[:50] = ib[:50]  # zero length
    ia[50:60], ib[50:60] = 5, rng.integers(0, len(p), 10)
    hit = swept_edges_collide(w, p, ia, ib, 0.45, 0.45, 0.02, 0.3)
    assert 0.05 < hit.mean() < 0.95
    assert hit.tolist() == swept_boxes_collide(w, p[ia], p[ib], 0.45, 0.45, 0.02, 0.3).tolist()
    assert hit.tolist() == swept_edges_collide(w, p, ib, ia, 0.45, 0.45, 0.02, 0.3).tolist()  # an edge either way round
    assert swept_edges_collide(w, p, ia[:0], ib[:0], 0.45, 0.45, 0.02, 0.3).shape == (0,)


def test_friction_regions_give_each_surface_its_friction():
    from mmplan.config import experiment_from_dict
    from mmplan.world import friction_regions, region_under
    from tests.conftest import MINIMAL

    world = {
        **MINIMAL["world"],
        "patches": [{"min": [6, 0], "max": [8, 20], "friction": {"static": 0.12, "kinetic": 0.1}, "name": "ice"}],
    }
    world["boxes"] = [world["boxes"][0], {**world["boxes"][1], "friction": {"static": 0.3, "kinetic": 0.25}}]
    cfg = experiment_from_dict({**MINIMAL, "world": world}, "x.yaml").world
    regions = friction_regions(cfg, 0.6, 0.54)
    assert [r.name for r in regions] == ["ground", "patches.0 (ice)", "platform top of box 1"]
    assert region_under(regions, 2.0, 2.0, 0.0).kinetic == 0.54  # the model's default on the ground
    assert region_under(regions, 7.0, 2.0, 0.0).name == "patches.0 (ice)"  # the patch over the ground
    assert region_under(regions, 17.0, 17.0, 2.0).static == 0.3  # the platform top
    assert region_under(regions, 17.0, 17.0, 0.0).name == "ground"  # below the top: the ground under it
    ground = experiment_from_dict({**MINIMAL, "world": {**world, "ground": {"friction": {"static": 0.8, "kinetic": 0.7}}}}, "x.yaml").world
    regions = friction_regions(ground, 0.6, 0.54)
    assert regions[0].kinetic == 0.7 and regions[2].kinetic == 0.25  # the world's ground; the box its own
