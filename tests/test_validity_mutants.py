"""State-rule boundaries the main tests leave open (written to kill statespaces/validity.py's mutants).

The bounds rule keeps the turn cylinder (radius r) inside the x/y walls and
the body between the floor and the ceiling: exactly at the limit is valid,
a micrometre past it is not, on every wall, in both modes.
"""

import numpy as np
import pytest

from mmplan.config import RobotConfig, WorldConfig
from mmplan.modes import Mode
from mmplan.statespaces.robot import RobotShape
from mmplan.statespaces.validity import state_is_valid, state_rejection
from mmplan.world import World

SHAPE = RobotShape.from_config(RobotConfig())
# bounds not starting at zero, and different in x and y, so each wall is its own number
WORLD = World(WorldConfig.model_validate({"bounds": {"min": [1, 2, 0.5], "max": [9, 7, 4]}}), 0.0)
TINY = 1e-6


@pytest.mark.parametrize("mode", [Mode.WALK, Mode.FLY])
def test_the_turn_cylinder_may_touch_each_wall_but_not_cross_it(mode):
    r = SHAPE.body(mode).turn_radius_m
    z = 0.5 if mode is Mode.WALK else 1.5
    inside = [(1 + r, 4.0), (9 - r, 4.0), (5.0, 2 + r), (5.0, 7 - r)]
    outside = [(1 + r - TINY, 4.0), (9 - r + TINY, 4.0), (5.0, 2 + r - TINY), (5.0, 7 - r + TINY)]
    for x, y in inside:
        assert state_rejection(WORLD, SHAPE, (x, y, z), mode) is None, (x, y)
    for x, y in outside:
        assert "outside the world bounds" in state_rejection(WORLD, SHAPE, (x, y, z), mode), (x, y)
        assert not state_is_valid(WORLD, SHAPE, (x, y, z), mode)


def test_the_body_stays_between_floor_and_ceiling():
    top = SHAPE.fly.top_m
    assert state_rejection(WORLD, SHAPE, (5, 4, 4 - top), Mode.FLY) is None
    assert "in z" in state_rejection(WORLD, SHAPE, (5, 4, 4 - top + TINY), Mode.FLY)
    assert state_rejection(WORLD, SHAPE, (5, 4, 0.5), Mode.FLY) is None  # standing on the floor
    assert state_rejection(WORLD, SHAPE, (5, 4, 0.5 - 1e-10), Mode.FLY) is None  # round-off below it
    assert "in z" in state_rejection(WORLD, SHAPE, (5, 4, 0.5 - 1e-3), Mode.FLY)  # below the floor
    assert "in z" in state_rejection(WORLD, SHAPE, (5, 4, -0.2), Mode.FLY)
    message = state_rejection(WORLD, SHAPE, (5, 4, 3.9), Mode.FLY)
    assert f"z + [{SHAPE.fly.clearance_m:.2f}, {top:.2f}] m" in message
    r = SHAPE.walk.turn_radius_m
    assert f"needs {r:.2f} m from the x/y walls" in state_rejection(WORLD, SHAPE, (1.0, 4.0, 0.5), Mode.WALK)


def test_the_fcl_sweep_heads_the_body_along_the_edge_and_keeps_its_size_on_a_vertical_edge():
    from mmplan.statespaces.validity import edge_rejection

    both = (Mode.WALK, Mode.FLY)
    # a wall whose face is at x = 5.5
    world = World(WorldConfig.model_validate({"bounds": {"min": [0, 0, 0], "max": [10, 10, 5]}, "boxes": [{"center": [6.5, 5, 2], "size": [2, 10, 4]}]}), 0.0)
    for with_fcl in (True, False):
        # vertical climb 0.5 m from the face: the fly body reaches 0.45 m along its default heading (+x)
        assert edge_rejection(world, SHAPE, np.inf, both, (5.0, 5.0, 1.0), Mode.FLY, (5.0, 5.0, 2.0), Mode.FLY, sweep_with_fcl=with_fcl, ends_known_valid=True) is None
        assert edge_rejection(world, SHAPE, np.inf, both, (5.1, 5.0, 1.0), Mode.FLY, (5.1, 5.0, 2.0), Mode.FLY, sweep_with_fcl=with_fcl, ends_known_valid=True) is not None
        # a short walk along +y, 0.25 m from the face: 0.2 m half-width across the edge clears it,
        # a body turned across the edge (0.3 m half-length) would not
        a, b = (5.25, 4.0, 0.0), (5.25, 4.5, 0.0)
        assert edge_rejection(world, SHAPE, np.inf, both, a, Mode.WALK, b, Mode.WALK, sweep_with_fcl=with_fcl, ends_known_valid=True) is None
        assert edge_rejection(world, SHAPE, np.inf, both, (5.35, 4.0, 0.0), Mode.WALK, (5.35, 4.5, 0.0), Mode.WALK, sweep_with_fcl=with_fcl, ends_known_valid=True) is not None


def test_an_edge_is_checked_at_its_ends_and_may_be_exactly_r_long():
    from mmplan.statespaces.validity import edge_rejection

    both = (Mode.WALK, Mode.FLY)
    world = World(WorldConfig.model_validate({"bounds": {"min": [0, 0, 0], "max": [10, 10, 5]}, "boxes": [{"center": [5, 8, 1], "size": [2, 2, 2]}]}), 0.0)
    assert edge_rejection(world, SHAPE, 4.0, both, (2.0, 1.0, 0.0), Mode.WALK, (2.0, 5.0, 0.0), Mode.WALK) is None  # exactly R
    assert "longer than R = 4.0 m" in edge_rejection(world, SHAPE, 4.0, both, (2.0, 1.0, 0.0), Mode.WALK, (2.0, 5.0 + TINY, 0.0), Mode.WALK)
    inside_box = (5.0, 8.0, 0.0)
    for a, b in (((5.0, 5.0, 0.0), inside_box), (inside_box, (5.0, 5.0, 0.0))):
        reason = edge_rejection(world, SHAPE, np.inf, both, a, Mode.WALK, b, Mode.WALK)
        assert reason.startswith("end state in collision"), reason
        assert edge_rejection(world, SHAPE, np.inf, both, a, Mode.WALK, b, Mode.WALK, sweep_with_fcl=False).startswith("end state")
    # a caller that has checked the ends itself skips them: then the sweep decides
    assert edge_rejection(world, SHAPE, np.inf, both, (5.0, 5.0, 0.0), Mode.WALK, inside_box, Mode.WALK, ends_known_valid=True) == "swept body hits a box"


def test_the_ompl_checkers_ask_the_table_first_then_the_rules():
    import ompl.base as ob

    from mmplan.statespaces.space import make_state_space, write_state
    from mmplan.statespaces.validity import EdgeTable, MultiModalMotionValidator, WorldValidityChecker

    world = World(WorldConfig.model_validate({"bounds": {"min": [0, 0, 0], "max": [10, 10, 5]}, "boxes": [{"center": [5, 8, 1], "size": [2, 2, 2]}]}), 0.0)
    space = make_state_space(world)
    si = ob.SpaceInformation(space)

    def state(p, mode):
        s = space.allocState()
        write_state(s, p, 0.0, mode)
        return s

    checker = WorldValidityChecker(si, world, SHAPE)
    assert checker.isValid(state((2.0, 2.0, 0.0), Mode.WALK)) and checker.isValid(state((2.0, 2.0, 1.0), Mode.FLY))
    assert not checker.isValid(state((2.0, 2.0, 1.0), Mode.WALK)) and not checker.isValid(state((5.0, 8.0, 1.0), Mode.FLY))
    a, b, c = (2.0, 1.0, 0.0), (2.0, 3.0, 0.0), (2.0, 5.0, 0.0)
    # the table says a-b is invalid and b-c valid (whatever the geometry): it is believed
    table = EdgeTable()
    table.add_states(np.array([a, b, c]), np.full(3, Mode.WALK.index))
    table.add_edges(np.array([[1, 2]]), np.array([2.0]))  # a-b screened out: the table holds no edge for it
    validator = MultiModalMotionValidator(si, world, SHAPE, 4.0, (Mode.WALK, Mode.FLY), table)
    W = Mode.WALK
    assert validator.checkMotion(state(b, W), state(c, W)) and not validator.checkMotion(state(a, W), state(b, W))
    assert (validator.table_checks, validator.direct_checks) == (2, 0)
    # a state the table does not know: the edge rules decide (length limit R = 4 m, the box)
    assert validator.checkMotion(state(a, W), state((2.0, 4.9, 0.0), W))
    assert not validator.checkMotion(state(a, W), state((2.0, 5.1, 0.0), W))
    assert not validator.checkMotion(state((5.0, 5.0, 0.0), W), state((5.0, 8.0, 2.0), W))
    assert (validator.table_checks, validator.direct_checks) == (2, 3)


def test_the_batch_applies_each_edge_rule_like_edge_rejection():
    from mmplan.statespaces.validity import batch_edge_validity, edge_rejection, transform_clearance

    W, F = Mode.WALK, Mode.FLY
    # a wall whose face is at x = 7.5 (its top at 3 m) and a walkable platform
    world = World(
        WorldConfig.model_validate(
            {
                "bounds": {"min": [0, 0, 0], "max": [12, 12, 6]},
                "boxes": [{"center": [8, 6, 1.5], "size": [1, 8, 3]}, {"center": [2.5, 10, 0.5], "size": [3, 2, 1], "walkable": True}],
            }
        ),
        0.0,
    )
    nodes = [
        ((7.0, 5.0, 0.0), W),  # 0: the walking body fits 0.5 m from the wall, the flying one does not
        ((7.0, 5.0, 3.5), F),  # 1: above it
        ((2.0, 2.0, 0.0), W),  # 2
        ((2.0, 6.0, 0.0), W),  # 3: exactly R = 4 m from 2
        ((2.5, 10.0, 1.0), W),  # 4: on the platform
        ((2.0, 6.0, 2.0), F),  # 5
    ]
    p = np.array([n[0] for n in nodes])
    modes = np.array([n[1].index for n in nodes])
    surface = np.array([world.surface_under(q, SHAPE.walk.turn_radius_m).surface_id if m is W else -1 for q, m in nodes])
    can = np.ones(len(nodes), bool)
    can[modes == W.index] = transform_clearance(world, SHAPE, p[modes == W.index])
    assert can.tolist() == [False, True, True, True, True, True]
    pairs = np.array([[0, 1], [1, 0], [2, 3], [3, 2], [3, 4], [3, 5], [5, 3], [2, 5]])
    for allowed in ((W, F), (W,), (F,)):
        batch = batch_edge_validity(world, SHAPE, 4.0, allowed, p, modes, surface, can, pairs)
        single = [edge_rejection(world, SHAPE, 4.0, allowed, p[i], nodes[i][1], p[j], nodes[j][1]) is None for i, j in pairs]
        assert batch.tolist() == single, allowed
    both = batch_edge_validity(world, SHAPE, 4.0, (W, F), p, modes, surface, can, pairs)
    # no room to transform at the walk end (either end); exactly R is allowed; different surfaces are not
    assert both.tolist() == [False, False, True, True, False, True, True, False]  # 2-5 is longer than R
