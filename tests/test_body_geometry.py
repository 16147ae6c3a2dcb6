"""The robot's collision bodies have the documented size, in every check that uses them.

A box just above the body's top (clearance + height above the feet) leaves a
state or edge free; the same box 5 mm lower blocks it, in the state check,
the fcl edge check, the vectorised edge check and the batch used to build
roadmaps.  End to end, the planner does not walk under a slab lower than the
walking body.
"""

import re

import numpy as np
import pytest
import yaml

import mmplan
from mmplan.config import RobotConfig, WorldConfig, experiment_from_dict
from mmplan.modes import Mode
from mmplan.statespaces.robot import RobotShape
from mmplan.statespaces.validity import batch_edge_validity, edge_rejection, state_rejection
from mmplan.world import World
from tests.conftest import ROOT

# README, "Experiment files": length, width, height above the feet; clearance under the body
WALK_SIZE_M, FLY_SIZE_M, CLEARANCE_M = (0.60, 0.40, 0.45), (0.90, 0.90, 0.30), 0.02
DELTA_M = 0.005


def test_the_defaults_are_the_readmes_husky_sizes():
    block = re.search(r"```yaml\n(world:.*?)```", (ROOT / "README.md").read_text(), re.S).group(1)
    documented = yaml.safe_load(block)["robot"]
    assert tuple(documented["walk"]["size"]) == WALK_SIZE_M and tuple(documented["fly"]["size"]) == FLY_SIZE_M
    assert documented["clearance_m"] == CLEARANCE_M
    robot = RobotConfig()
    assert tuple(robot.walk.size) == WALK_SIZE_M and tuple(robot.fly.size) == FLY_SIZE_M and robot.clearance_m == CLEARANCE_M
    shape = RobotShape.from_config(robot)
    for body, size in ((shape.walk, WALK_SIZE_M), (shape.fly, FLY_SIZE_M)):
        assert (body.length_m, body.width_m, body.height_m) == size
        assert body.top_m == pytest.approx(CLEARANCE_M + size[2], abs=1e-12)
        assert body.turn_radius_m == pytest.approx(0.5 * np.hypot(size[0], size[1]), abs=1e-12)


def _world_with_slab(z_bottom_m: float, x_range=(0.0, 10.0)) -> World:
    """A 10 x 10 x 4 m world with one slab over the whole width, its underside at z_bottom_m."""
    slab = {"center": [sum(x_range) / 2, 5.0, z_bottom_m + 0.5], "size": [x_range[1] - x_range[0], 10.0, 1.0]}
    return World(WorldConfig.model_validate({"bounds": {"min": [0, 0, 0], "max": [10, 10, 4]}, "boxes": [slab]}), 0.0)


@pytest.mark.parametrize("mode, z_feet_m, height_m", [(Mode.WALK, 0.0, WALK_SIZE_M[2]), (Mode.FLY, 1.0, FLY_SIZE_M[2])])
def test_a_state_fits_under_a_slab_just_above_its_top_and_not_just_below(mode, z_feet_m, height_m):
    shape = RobotShape.from_config(RobotConfig())
    top_m = z_feet_m + CLEARANCE_M + height_m
    p = (5.0, 5.0, z_feet_m)
    assert state_rejection(_world_with_slab(top_m + DELTA_M), shape, p, mode) is None
    assert "in collision" in state_rejection(_world_with_slab(top_m - DELTA_M), shape, p, mode)


@pytest.mark.parametrize("mode, z_feet_m, height_m", [(Mode.WALK, 0.0, WALK_SIZE_M[2]), (Mode.FLY, 1.0, FLY_SIZE_M[2])])
def test_an_edge_passes_under_a_slab_just_above_its_top_and_not_just_below(mode, z_feet_m, height_m):
    shape = RobotShape.from_config(RobotConfig())
    top_m = z_feet_m + CLEARANCE_M + height_m
    a, b = np.array([1.5, 5.0, z_feet_m]), np.array([8.5, 5.0, z_feet_m])
    for z_bottom, free in ((top_m + DELTA_M, True), (top_m - DELTA_M, False)):
        world = _world_with_slab(z_bottom, x_range=(4.0, 6.0))  # the ends stand clear of it
        for with_fcl in (True, False):
            reason = edge_rejection(world, shape, np.inf, (Mode.WALK, Mode.FLY), a, mode, b, mode, sweep_with_fcl=with_fcl)
            assert (reason is None) is free, (z_bottom, with_fcl, reason)
        on_ground = mode is Mode.WALK
        batch = batch_edge_validity(
            world, shape, np.inf, (Mode.WALK, Mode.FLY), np.array([a, b]), np.array([mode.index] * 2),
            np.array([0, 0] if on_ground else [-1, -1]), np.array([True, True]), np.array([[0, 1]]),
        )
        assert bool(batch[0]) is free, z_bottom


def test_the_planner_does_not_walk_under_a_slab_lower_than_the_walking_body():
    # underside at 0.6 m: the walking body (top 0.47 m) plus the 0.25 m margin does not fit under it
    exp = experiment_from_dict(
        {
            "world": {"bounds": {"min": [0, 0, 0], "max": [10, 6, 4]}, "boxes": [{"name": "slab", "center": [5, 3, 0.7], "size": [2, 6, 0.2]}]},
            "start": {"position": [1, 3, 0], "mode": "walk"},
            "goal": {"position": [9, 3, 0], "mode": "walk"},
            "planner": {"walk_nodes": 150, "fly_nodes": 150, "radius": 3.0, "seed": 0},
        },
        "slab.yaml",
    )
    result = mmplan.plan(exp)
    assert result.solved, result.message
    walk_edges = [(a, b) for a, b in zip(result.waypoints[:-1], result.waypoints[1:]) if a.mode is b.mode is Mode.WALK]
    margin = exp.robot.safety_margin_m + 0.5 * np.hypot(*WALK_SIZE_M[:2])
    for a, b in walk_edges:  # no walk edge gets near the slab's footprint (x in [4, 6])
        assert max(a.position[0], b.position[0]) <= 4.0 - margin + 1e-9 or min(a.position[0], b.position[0]) >= 6.0 + margin - 1e-9
    assert result.breakdown.transitions >= 2  # it flies over instead
