"""Walking priced per surface (costs.surfaces): a walk edge split over friction patches."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from mmplan.config import experiment_from_dict
from mmplan.costs.energy import EnergyModel, edge_energy_J, heuristic_J, path_energy
from mmplan.costs.surfaces import cheapest_walk_factor, walk_factor, walk_pieces
from mmplan.modes import Mode
from mmplan.planner import plan
from mmplan.world import walk_regions
from tests.conftest import MINIMAL

WET = {"min": [6, 0], "max": [8, 20], "friction": {"static": 0.19, "kinetic": 0.17}, "name": "wet"}  # trot 0.2 m/s (the lowest walkable row)
ICE = {"min": [10, 0], "max": [11, 20], "friction": {"static": 0.12, "kinetic": 0.1}, "name": "ice"}  # no trot holds


def _experiment(patches, boxes=()):
    world = {"bounds": {"min": [0, 0, 0], "max": [20, 20, 8]}, "boxes": list(boxes), "patches": patches}
    return experiment_from_dict({**MINIMAL, "world": world, "start": {"position": [2, 10, 0]}, "goal": {"position": [18, 10, 0]}}, "x.yaml")


def test_a_walk_edge_is_split_into_the_pieces_over_each_surface():
    exp = _experiment([WET, ICE])
    regions = walk_regions(exp)
    f = exp.costs.walk_speed_mps / 0.2  # the planner's walk speed over the trot friction_gait calibrated for mu_c 0.17
    pieces = walk_pieces(regions, [2, 5, 0], [9, 5, 0])
    assert [(regions[k].name, round(d, 9)) for k, d in pieces] == [("ground", 4.0), ("patches.0 (wet)", 2.0), ("ground", 1.0)]
    wet = regions[1]
    assert wet.walkable and wet.speed_factor == pytest.approx(f)
    assert walk_factor(regions, [2, 5, 0], [9, 5, 0]) == pytest.approx((4 + 2 * f + 1) / 7)
    assert math.isinf(walk_factor(regions, [9, 5, 0], [12, 5, 0]))  # across the ice
    diagonal = walk_pieces(regions, [5, 1, 0], [9, 5, 0])  # enters and leaves the patch through its sides
    assert sum(d for _, d in diagonal) == pytest.approx(math.hypot(4, 4))
    assert [round(d, 9) for _, d in diagonal] == [round(math.sqrt(2), 9), round(2 * math.sqrt(2), 9), round(math.sqrt(2), 9)]


def test_energy_pays_each_piece_at_its_surface_and_the_heuristic_stays_admissible():
    exp = _experiment([WET])
    regions = walk_regions(exp)
    plain = EnergyModel.from_config(exp.costs)
    model = dataclasses.replace(plain, walk_regions=regions)
    a, b = np.array([2.0, 5.0, 0.0]), np.array([9.0, 5.0, 0.0])
    w = Mode.WALK.index
    f = exp.costs.walk_speed_mps / 0.2
    assert edge_energy_J(model, a, w, b, w) == pytest.approx(plain.walk_J_per_m * (4 + 2 * f + 1))
    assert path_energy(model, np.array([a, b]), np.array([w, w])).walk_J == pytest.approx(edge_energy_J(model, a, w, b, w))
    assert cheapest_walk_factor(regions) == 1.0  # the ground: the heuristic prices walking as before
    assert heuristic_J(model, a, w, b, w) <= edge_energy_J(model, a, w, b, w) + 1e-9
    assert heuristic_J(model, a, w, b, w) == pytest.approx(heuristic_J(plain, a, w, b, w))


def test_the_plan_walks_around_an_unwalkable_patch_and_refuses_to_stand_on_it():
    open_field = plan(_experiment([]))
    assert open_field.status == "solved" and open_field.breakdown.fly_m == 0.0
    # ice across the whole field except a gap at the top: walk around through the gap, never on the ice
    blocked = plan(_experiment([{**ICE, "min": [10, 0], "max": [11, 16]}]))
    assert blocked.status == "solved"
    regions = walk_regions(_experiment([{**ICE, "min": [10, 0], "max": [11, 16]}]))
    pts = np.array([wp.position for wp in blocked.waypoints])
    modes = [wp.mode for wp in blocked.waypoints]
    for p, q, ma, mb in zip(pts[:-1], pts[1:], modes[:-1], modes[1:]):
        if ma is Mode.WALK and mb is Mode.WALK:
            assert math.isfinite(walk_factor(regions, p, q))
    assert blocked.energy_J > open_field.energy_J  # the detour (or a hop) costs more than the straight walk
    with pytest.raises(Exception, match="too slippery"):  # a walk start on the ice
        plan(_experiment([ICE]).model_copy(update={"start": _experiment([]).start.model_copy(update={"position": (10.5, 10.0, 0.0)})}))
