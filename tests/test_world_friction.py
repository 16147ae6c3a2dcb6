"""The friction of the surfaces (mmplan.world.friction_regions, region_under, walk_regions) against hand values.

The world's bounds start at z = 0.5 and no rectangle is symmetric about the
origin, every static friction differs from its kinetic one and from every
other region's, so a swapped coordinate, corner or coefficient shows.  The
walk regions' trots come from a friction_gait table written here
(``simulation.walk.friction_gait``), not the default one.
"""

import math

import numpy as np
import pytest

from mmplan.config import experiment_from_dict
from mmplan.config_sim import WalkConfig
from mmplan.world import FrictionRegion, friction_regions, region_under, walk_regions

BOUNDS = {"min": [1, 2, 0.5], "max": [21, 17, 8.5]}
BOXES = [
    {"center": [6, 5, 1.5], "size": [2, 4, 2], "walkable": True, "name": "crate", "friction": {"static": 0.35, "kinetic": 0.3}},
    {"center": [15, 12, 2.5], "size": [1, 3, 4]},  # an obstacle: no region
    {"center": [12, 6, 1.0], "size": [4, 2, 1], "walkable": True},  # the ground's friction, no name
]
PATCHES = [
    {"min": [2, 10], "max": [5, 16], "friction": {"static": 0.12, "kinetic": 0.1}, "name": "ice"},
    {"min": [8, 11], "max": [9.5, 14], "friction": {"static": 0.27, "kinetic": 0.22}},
]
GAIT = [
    {"mu_kinetic": 0.15, "speed_mps": 0.1, "yaw_rate_radps": 0.1, "energy_per_m_J": 5.0},
    {"mu_kinetic": 0.22, "speed_mps": 0.2, "yaw_rate_radps": 0.2, "energy_per_m_J": 4.0},
    {"mu_kinetic": 0.3, "speed_mps": 0.5, "yaw_rate_radps": 0.3, "energy_per_m_J": 3.0},  # faster than the walk speed
]


def _world(ground=None):
    world = {"bounds": BOUNDS, "boxes": BOXES, "patches": PATCHES}
    if ground is not None:
        world["ground"] = {"friction": ground}
    return world


def _experiment(ground=None, walk_speed_mps=0.25):
    return experiment_from_dict(
        {
            "world": _world(ground),
            "start": {"position": [3, 4, 0.5]},
            "goal": {"position": [18, 15, 0.5]},
            "costs": {"walk_speed_mps": walk_speed_mps},
            "simulation": {"walk": {"friction_gait": GAIT}},
        },
        "x.yaml",
    )


def _fields(r):
    return (r.name, r.z_m, r.xy_min, r.xy_max, r.static, r.kinetic, r.walkable, r.speed_factor)


def test_the_regions_are_the_ground_its_patches_and_the_walkable_box_tops_in_order():
    regions = friction_regions(_experiment().world, 0.65, 0.55)
    assert [_fields(r) for r in regions] == [
        ("ground", 0.5, (1.0, 2.0), (21.0, 17.0), 0.65, 0.55, True, 1.0),  # the model's defaults: the world gives none
        ("patches.0 (ice)", 0.5, (2.0, 10.0), (5.0, 16.0), 0.12, 0.1, True, 1.0),
        ("patches.1", 0.5, (8.0, 11.0), (9.5, 14.0), 0.27, 0.22, True, 1.0),
        ("platform top of box 0 (crate)", 2.5, (5.0, 3.0), (7.0, 7.0), 0.35, 0.3, True, 1.0),
        ("platform top of box 2", 1.5, (10.0, 5.0), (14.0, 7.0), 0.65, 0.55, True, 1.0),  # the ground's friction
    ]
    for r in regions:
        assert all(isinstance(v, float) for v in (r.z_m, *r.xy_min, *r.xy_max, r.static, r.kinetic))


def test_the_worlds_ground_friction_is_the_grounds_and_that_of_a_box_top_without_its_own():
    regions = friction_regions(_experiment(ground={"static": 0.8, "kinetic": 0.7}).world, 0.65, 0.55)
    assert [(r.static, r.kinetic) for r in regions] == [(0.8, 0.7), (0.12, 0.1), (0.27, 0.22), (0.35, 0.3), (0.8, 0.7)]


def test_a_region_is_a_plain_walkable_rectangle_unless_said_otherwise():
    r = FrictionRegion("x", 0.0, (0.0, 0.0), (1.0, 1.0), 0.6, 0.5)
    assert r.walkable is True and r.speed_factor == 1.0


REGIONS = (
    FrictionRegion("ground", 0.0, (0.0, 0.0), (20.0, 20.0), 0.6, 0.5),
    FrictionRegion("patch", 0.0, (2.0, 3.0), (6.0, 9.0), 0.2, 0.15),  # over the ground, at its height
    FrictionRegion("low top", 1.0, (4.0, 4.0), (10.0, 10.0), 0.4, 0.35),
    FrictionRegion("high top", 3.0, (5.0, 5.0), (8.0, 8.0), 0.3, 0.25),
    FrictionRegion("twin", 3.0, (7.0, 5.0), (9.0, 8.0), 0.32, 0.27),  # as high as "high top", later
)


@pytest.mark.parametrize(
    "x, y, z, name",
    [
        (1.0, 1.0, 0.0, "ground"),
        (3.0, 5.0, 0.0, "patch"),  # the later one at the ground's height
        (2.0, 3.0, 0.0, "patch"),  # corners and sides belong to the rectangle (closed)
        (6.0, 9.0, 0.0, "patch"),
        (6.0, 3.0, 0.0, "patch"),
        (2.0, 9.0, 0.0, "patch"),
        (5.0, 5.0, 0.0, "patch"),  # under the tops: the ground's patch
        (5.0, 5.0, 0.949, "patch"),  # the low top is more than 0.05 m above
        (5.0, 5.0, 0.95, "low top"),  # exactly 0.05 m below a top stands on it
        (5.0, 5.0, 1.0, "low top"),
        (5.0, 5.0, 2.95, "high top"),  # the highest top within reach
        (5.0, 5.0, 7.0, "high top"),
        (7.5, 6.0, 3.0, "twin"),  # where two tops of one height overlap: the later
        (8.5, 6.0, 3.0, "twin"),
        (10.0, 10.0, 1.0, "low top"),
        (20.0, 20.0, 0.0, "ground"),
        (0.0, 0.0, 0.0, "ground"),
    ],
)
def test_the_region_under_a_point_is_the_highest_within_reach_the_later_at_equal_height(x, y, z, name):
    assert region_under(REGIONS, x, y, z).name == name


def test_the_region_under_a_point_outside_every_rectangle_or_below_all_is_none():
    assert region_under(REGIONS, 20.5, 5.0, 0.0) is None
    assert region_under(REGIONS, 5.0, -0.1, 0.0) is None
    assert region_under(REGIONS, 5.0, 5.0, -0.051) is None  # the ground is beyond reach above it
    assert region_under(REGIONS, 5.0, 5.0, -0.3, above_m=0.3).name == "patch"
    assert region_under(REGIONS, 5.0, 5.0, 0.5, above_m=0.5).name == "low top"
    assert region_under(REGIONS, 5.0, 5.0, 0.5, above_m=0.49).name == "patch"


def test_region_under_agrees_with_the_highest_latest_candidate_at_random_points():
    rng = np.random.default_rng(3)
    for x, y, z in rng.uniform([-1, -1, -0.2], [21, 21, 4], (2000, 3)):
        candidates = [(r.z_m, i) for i, r in enumerate(REGIONS) if r.xy_min[0] <= x <= r.xy_max[0] and r.xy_min[1] <= y <= r.xy_max[1] and r.z_m - z <= 0.05]
        got = region_under(REGIONS, x, y, z)
        assert got is (REGIONS[max(candidates)[1]] if candidates else None), (x, y, z)


def test_walk_regions_give_each_region_its_trot_or_mark_it_unwalkable():
    regions = walk_regions(_experiment(walk_speed_mps=0.25))
    assert [(r.name, r.kinetic) for r in regions] == [(r.name, r.kinetic) for r in friction_regions(_experiment().world, 0.6, 0.54)]
    by_name = {r.name: r for r in regions}
    # the model's ground (mu_c 0.54) and box 2 have the 0.3 row, whose 0.5 m/s trot outpaces the walk speed: factor 1
    assert by_name["ground"].walkable and by_name["ground"].speed_factor == 1.0
    assert by_name["platform top of box 2"].speed_factor == 1.0
    assert by_name["platform top of box 0 (crate)"].speed_factor == 1.0  # mu_c 0.3: exactly the row's mu
    assert by_name["patches.1"].walkable and by_name["patches.1"].speed_factor == pytest.approx(0.25 / 0.2)  # mu_c 0.22
    ice = by_name["patches.0 (ice)"]  # mu_c 0.1, below the first row (0.15): no trot holds
    assert not ice.walkable and math.isinf(ice.speed_factor)
    for r, f in zip(regions, friction_regions(_experiment().world, 0.6, 0.54)):
        assert (r.name, r.z_m, r.xy_min, r.xy_max, r.static, r.kinetic) == (f.name, f.z_m, f.xy_min, f.xy_max, f.static, f.kinetic)
    # a slower planner walk: the 0.2 m/s trot is no slower than it
    slow = {r.name: r for r in walk_regions(_experiment(walk_speed_mps=0.2))}
    assert slow["patches.1"].speed_factor == 1.0 and slow["ground"].speed_factor == 1.0


def test_walk_regions_take_the_ground_friction_of_the_model_when_the_world_gives_none():
    e = _experiment()
    model = e.model.model_copy(update={"ground": e.model.ground.model_copy(update={"mu_s": 0.2, "mu_c": 0.16})})
    regions = walk_regions(e.model_copy(update={"model": model}))
    assert (regions[0].static, regions[0].kinetic) == (0.2, 0.16)
    assert regions[0].walkable and regions[0].speed_factor == pytest.approx(0.25 / 0.1)  # the 0.15 row
    assert regions[4].speed_factor == pytest.approx(0.25 / 0.1)  # box 2's top has the ground's


def test_the_gait_of_a_surface_is_the_row_of_the_largest_mu_not_above_its_own():
    walk = WalkConfig.model_validate({"friction_gait": GAIT})
    assert walk.gait_at(0.1499) is None
    assert walk.gait_at(0.15).speed_mps == 0.1
    assert walk.gait_at(0.15 - 1e-13).speed_mps == 0.1  # round-off below a row's mu still holds it
    assert walk.gait_at(0.2199).speed_mps == 0.1
    assert walk.gait_at(0.22).speed_mps == 0.2
    assert walk.gait_at(0.3).speed_mps == 0.5
    assert walk.gait_at(2.0).speed_mps == 0.5
