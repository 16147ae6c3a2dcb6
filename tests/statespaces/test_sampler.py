import numpy as np

from mmplan.config import RobotConfig, WorldConfig
from mmplan.modes import Mode
from mmplan.statespaces.robot import RobotShape
from mmplan.statespaces.sampler import draw_nodes
from mmplan.statespaces.validity import state_rejection
from mmplan.world import World

WORLD = World(
    WorldConfig.model_validate(
        {
            "bounds": {"min": [0, 0, 0], "max": [20, 20, 8]},
            "boxes": [
                {"center": [10, 10, 2], "size": [1, 12, 4]},
                {"center": [15, 5, 1], "size": [8, 8, 2], "walkable": True},
            ],
        }
    ),
    0.0,
)
SHAPE = RobotShape.from_config(RobotConfig())


def test_counts_validity_and_surfaces():
    nodes = draw_nodes(WORLD, SHAPE, 300, 200, np.random.default_rng(0))
    assert nodes.count(Mode.WALK) == 300 and nodes.count(Mode.FLY) == 200
    for p, m, s in zip(nodes.positions_m, nodes.modes, nodes.surface_ids):
        mode = Mode.from_index(m)
        assert state_rejection(WORLD, SHAPE, p, mode) is None
        if mode is Mode.WALK:
            assert p[2] == WORLD.surfaces[s].z_m
        else:
            assert s == -1 and p[2] >= 0


def test_walk_nodes_are_area_weighted():
    """The fraction on the platform top matches its share of the walkable area (binomial, 5 sigma)."""
    n = 3000
    nodes = draw_nodes(WORLD, SHAPE, n, 0, np.random.default_rng(3))
    r = SHAPE.walk.turn_radius_m
    top = WORLD.surfaces[1].area_m2(r)
    ground = WORLD.surfaces[0].area_m2(r)
    # ground nodes under the platform or wall are rejected: estimate the free ground area by Monte Carlo
    rng = np.random.default_rng(7)
    pts = rng.uniform(r, 20 - r, size=(20000, 2))
    free = np.mean([state_rejection(WORLD, SHAPE, [x, y, 0.0], Mode.WALK) is None for x, y in pts])
    p_top = top / (top + ground * free)
    observed = np.mean(nodes.surface_ids == 1)
    sigma = np.sqrt(p_top * (1 - p_top) / n)
    assert abs(observed - p_top) < 5 * sigma + 0.01


def test_same_seed_same_nodes_bit_for_bit():
    a = draw_nodes(WORLD, SHAPE, 50, 50, np.random.default_rng(11))
    b = draw_nodes(WORLD, SHAPE, 50, 50, np.random.default_rng(11))
    c = draw_nodes(WORLD, SHAPE, 50, 50, np.random.default_rng(12))
    assert np.array_equal(a.positions_m, b.positions_m) and np.array_equal(a.yaws_rad, b.yaws_rad)
    assert not np.array_equal(a.positions_m, c.positions_m)
