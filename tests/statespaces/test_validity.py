import numpy as np
import pytest
from scipy.spatial import cKDTree

from mmplan.config import RobotConfig
from mmplan.modes import Mode
from mmplan.statespaces.robot import RobotShape
from mmplan.statespaces.sampler import draw_nodes
from mmplan.statespaces.validity import batch_edge_validity, edge_rejection, state_rejection, transform_clearance
from mmplan.world import World
from tests.reference_worlds import FOUR_BOXES

WORLD = World(FOUR_BOXES, 0.0)
# the planner's default margin: obstacles inflated, walkable boxes with their rims
WORLD_MARGIN = World(WORLD.config, RobotConfig().safety_margin_m)
SHAPE = RobotShape.from_config(RobotConfig())
BOTH = (Mode.WALK, Mode.FLY)


def _candidates(world, seed=0, radius=4.0):
    nodes = draw_nodes(world, SHAPE, 150, 150, np.random.default_rng(seed))
    pairs = cKDTree(nodes.positions_m).query_pairs(radius + 0.5, output_type="ndarray")
    walk = nodes.modes == Mode.WALK.index
    can = np.ones(len(nodes), bool)
    can[walk] = transform_clearance(world, SHAPE, nodes.positions_m[walk])
    return nodes, pairs, can


@pytest.mark.parametrize("margin", [False, True])
@pytest.mark.parametrize("modes", [BOTH, (Mode.FLY,), (Mode.WALK,)])
def test_batch_agrees_with_fcl_on_every_candidate_edge(modes, margin):
    world = WORLD_MARGIN if margin else WORLD
    nodes, pairs, can = _candidates(world)
    batch = batch_edge_validity(world, SHAPE, 4.0, modes, nodes.positions_m, nodes.modes, nodes.surface_ids, can, pairs)
    single = np.array(
        [
            edge_rejection(world, SHAPE, 4.0, modes, nodes.positions_m[i], Mode.from_index(nodes.modes[i]), nodes.positions_m[j], Mode.from_index(nodes.modes[j])) is None
            for i, j in pairs
        ]
    )
    assert len(pairs) > 2000
    assert 0.05 < batch.mean() < 0.95  # both answers occur
    mismatch = np.flatnonzero(batch != single)
    assert mismatch.size == 0, f"{mismatch.size} of {len(pairs)} edges disagree, e.g. {pairs[mismatch[:3]].tolist()}"
    # the one-edge vectorised path (used by path refinement) gives the same answers
    some = pairs[:: max(1, len(pairs) // 400)]
    one_by_one = [
        edge_rejection(world, SHAPE, 4.0, modes, nodes.positions_m[i], Mode.from_index(nodes.modes[i]), nodes.positions_m[j], Mode.from_index(nodes.modes[j]), sweep_with_fcl=False) is None
        for i, j in some
    ]
    assert one_by_one == single[:: max(1, len(pairs) // 400)].tolist()


def test_edge_rules():
    W, F = Mode.WALK, Mode.FLY
    assert edge_rejection(WORLD, SHAPE, 4.0, BOTH, [1, 1, 0], W, [1, 4, 0], W) is None
    assert "longer than R" in edge_rejection(WORLD, SHAPE, 4.0, BOTH, [1, 1, 0], W, [1, 6, 0], W)
    assert "swept body hits" in edge_rejection(WORLD, SHAPE, 4.0, BOTH, [4.5, 5, 0], W, [7.5, 5, 0], W)
    assert "different surfaces" in edge_rejection(WORLD, SHAPE, 4.0, BOTH, [7.5, 9.5, 0], W, [9.5, 9.5, 1.5], W)
    # take off beside the platform (a steep climb clears its edge), land on its top
    assert edge_rejection(WORLD, SHAPE, 4.0, BOTH, [7.2, 9.5, 0], W, [7.4, 9.5, 3.0], F) is None
    assert "swept body hits" in edge_rejection(WORLD, SHAPE, 4.0, BOTH, [7.2, 9.5, 0], W, [9.0, 9.5, 2.0], F)
    assert edge_rejection(WORLD, SHAPE, 4.0, BOTH, [7.4, 9.5, 3.0], F, [9.5, 9.5, 1.5], W) is None
    assert "not among the allowed" in edge_rejection(WORLD, SHAPE, 4.0, (W,), [7.2, 9.5, 0], W, [7.4, 9.5, 3.0], F)
    assert "not among the allowed" in edge_rejection(WORLD, SHAPE, 4.0, (F,), [1, 1, 0], W, [1, 4, 0], W)
    # 0.5 m from the wall the walking body fits (turn radius 0.36 m) but the unfolded one (0.64 m) does not
    assert state_rejection(WORLD, SHAPE, [7.0, 5, 0], W) is None
    assert "no room to transform" in edge_rejection(WORLD, SHAPE, 4.0, BOTH, [7.0, 5, 0], W, [8, 5, 3.5], F)


def test_state_rules_name_the_reason():
    W, F = Mode.WALK, Mode.FLY
    assert "outside the world bounds" in state_rejection(WORLD, SHAPE, [0.1, 5, 0], W)
    assert "outside the world bounds in z" in state_rejection(WORLD, SHAPE, [5, 5, 5.9], F)
    assert "not on a walkable surface" in state_rejection(WORLD, SHAPE, [2, 5, 0.5], W)
    assert "in collision" in state_rejection(WORLD, SHAPE, [6, 6, 0], W)
    assert state_rejection(WORLD, SHAPE, [9.5, 9.5, 1.5], W) is None
