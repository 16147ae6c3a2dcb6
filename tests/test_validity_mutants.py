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
