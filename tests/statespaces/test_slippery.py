"""The walkable-region rule of statespaces.validity: the walking robot's feet stay off surfaces no trot holds.

A walk state within the walking body's turn radius r of an unwalkable region
(at its height) is invalid ("slippery"), and so is a walk edge passing within
r of one; flying over it, and taking off or landing beside it, is allowed.
The state rule, ``edge_rejection`` and the roadmap's ``batch_edge_validity``
are held to hand answers in a world with an ice patch on the ground (a gap
past its end) and a platform whose top is just as slippery.
"""

import numpy as np
import pytest

from mmplan.config import RobotConfig, experiment_from_dict
from mmplan.modes import Mode
from mmplan.statespaces.robot import RobotShape
from mmplan.statespaces.validity import batch_edge_validity, edge_rejection, state_is_valid, state_rejection, transform_clearance
from mmplan.world import World, walk_regions

W, F = Mode.WALK, Mode.FLY
BOTH = (W, F)
SHAPE = RobotShape.from_config(RobotConfig())
R = SHAPE.walk.turn_radius_m  # 0.36 m
ICE = {"static": 0.12, "kinetic": 0.1}  # below the default friction_gait's first row (mu_c 0.2): no trot holds


def _world(patches, boxes=(), regions=True):
    exp = experiment_from_dict(
        {
            "world": {"bounds": {"min": [0, 0, 0], "max": [20, 12, 6]}, "boxes": list(boxes), "patches": patches},
            "start": {"position": [2, 2, 0]},
            "goal": {"position": [18, 2, 0]},
        },
        "x.yaml",
    )
    return World(exp.world, 0.0, walk_regions(exp) if regions else ())


LAKE = {"center": [15, 4, 0.5], "size": [4, 4, 1], "walkable": True, "friction": ICE, "name": "lake"}
PILLAR = {"center": [9, 2, 1], "size": [1, 1, 2]}  # standing on the ice
WORLD = _world([{"min": [8, 0], "max": [10, 8], "friction": ICE, "name": "ice"}], [LAKE, PILLAR])
# the same geometry without friction data, and with a patch every trot holds
NO_REGIONS = _world([{"min": [8, 0], "max": [10, 8], "friction": ICE}], [LAKE, PILLAR], regions=False)
WALKABLE = _world([{"min": [8, 0], "max": [10, 8], "friction": {"static": 0.3, "kinetic": 0.25}}], [{**LAKE, "friction": {"static": 0.3, "kinetic": 0.25}}, PILLAR])


@pytest.mark.parametrize(
    "p, mode, problem",
    [
        ((5.0, 4.0, 0.0), W, None),
        ((9.0, 4.0, 0.0), W, "slippery"),  # on the ice
        ((8.0 - R + 0.01, 4.0, 0.0), W, "slippery"),  # beside it, its feet within r
        ((8.0 - R - 0.01, 4.0, 0.0), W, None),
        ((9.0, 8.0 + R - 0.01, 0.0), W, "slippery"),
        ((9.0, 8.0 + R + 0.01, 0.0), W, None),  # in the gap past its end
        ((9.0, 4.0, 0.0), F, None),  # the flying robot's feet touch nothing
        ((9.0, 4.0, 2.5), F, None),
        ((15.0, 4.0, 1.0), W, "slippery"),  # on the platform's slippery top
        ((12.5, 4.0, 0.0), W, None),  # on the ground beside the platform: the top is 1 m up
        ((9.0, 4.0, 0.5), W, "surface"),  # not on a surface at all: that reason first
        ((9.0, 2.4, 0.0), W, "slippery"),  # on the ice and against the pillar: slippery first
        ((9.0, 2.4, 0.0), F, "collision"),
    ],
)
def test_a_walk_state_keeps_its_feet_r_off_any_unwalkable_surface(p, mode, problem):
    reason = state_rejection(WORLD, SHAPE, p, mode)
    assert state_is_valid(WORLD, SHAPE, p, mode) is (problem is None)
    expected = {
        None: None,
        "slippery": "too slippery for any trot",
        "surface": "not on a walkable surface",
        "collision": "in collision",
    }[problem]
    assert (reason is None) if expected is None else (expected in reason), reason


def test_the_slippery_message_names_the_region_and_the_radius():
    assert state_rejection(WORLD, SHAPE, (9.0, 4.0, 0.0), W) == (
        f"within {R:.2f} m of patches.0 (ice), too slippery for any trot (simulation.walk.friction_gait)"
    )
    assert "platform top of box 0 (lake)" in state_rejection(WORLD, SHAPE, (15.0, 4.0, 1.0), W)


def test_without_friction_data_or_on_surfaces_a_trot_holds_the_robot_walks_anywhere():
    for world in (NO_REGIONS, WALKABLE):
        assert state_rejection(world, SHAPE, (9.0, 4.0, 0.0), W) is None
        assert state_rejection(world, SHAPE, (15.0, 4.0, 1.0), W) is None
        assert edge_rejection(world, SHAPE, 20.0, BOTH, (5.0, 4.0, 0.0), W, (12.0, 4.0, 0.0), W) is None


# (a, its mode, b, its mode, the reason's key words or None)
EDGES = [
    ((5.0, 4.0, 0.0), W, (12.0, 4.0, 0.0), W, "too slippery to walk"),  # across the ice
    ((5.0, 10.0, 0.0), W, (12.0, 10.0, 0.0), W, None),  # through the gap
    ((5.0, 8.0 + R - 0.01, 0.0), W, (12.0, 8.0 + R - 0.01, 0.0), W, "too slippery to walk"),  # past its end, feet within r
    ((5.0, 8.0 + R + 0.01, 0.0), W, (12.0, 8.0 + R + 0.01, 0.0), W, None),
    ((5.0, 4.0, 0.0), W, (7.5, 11.0, 0.0), W, None),  # towards the gap, clear of the ice
    ((5.0, 6.0, 0.0), W, (11.0, 11.0, 0.0), W, "too slippery to walk"),  # cuts the ice's corner
    ((5.0, 4.0, 0.0), W, (12.0, 4.0, 2.0), F, None),  # take off beside it and fly over
    ((5.0, 4.0, 2.0), F, (12.0, 4.0, 0.0), W, None),  # fly over and land beyond
    ((5.0, 4.0, 2.0), F, (12.0, 4.0, 2.0), F, None),
    ((5.0, 4.0, 3.0), F, (15.0, 4.0, 1.0), W, "end state"),  # landing on the slippery top
    ((12.5, 1.0, 0.0), W, (12.5, 7.0, 0.0), W, None),  # along the platform's foot, on the ground
]


def _reason(world, a, ma, b, mb, **kw):
    return edge_rejection(world, SHAPE, 20.0, BOTH, a, ma, b, mb, **kw)


@pytest.mark.parametrize("a, ma, b, mb, words", EDGES)
def test_a_walk_edge_keeps_its_feet_r_off_any_unwalkable_surface_flights_pass_over(a, ma, b, mb, words):
    reason = _reason(WORLD, a, ma, b, mb)
    assert (reason is None) if words is None else (words in reason), reason
    if words != "end state":  # the rule is the edge's own: it holds with the ends known valid too
        assert _reason(WORLD, a, ma, b, mb, ends_known_valid=True) == reason
        assert _reason(WORLD, a, ma, b, mb, sweep_with_fcl=False) == reason
    if words == "too slippery to walk":
        assert reason == f"walk edge passes within {R:.2f} m of patches.0 (ice), too slippery to walk"
        assert _reason(NO_REGIONS, a, ma, b, mb) is None and _reason(WALKABLE, a, ma, b, mb) is None


def _nodes(world, points):
    p = np.array([q for q, _ in points], dtype=float)
    modes = np.array([m.index for _, m in points])
    surface = np.array([world.surface_under(q, R).surface_id if m is W else -1 for q, m in points])
    can = np.ones(len(points), bool)
    can[modes == W.index] = transform_clearance(world, SHAPE, p[modes == W.index])
    return p, modes, surface, can


def test_the_roadmap_batch_applies_the_rule_like_edge_rejection():
    """Every hand edge whose ends are valid states (the batch's promise), both directions, with
    both modes allowed and with walking alone, in the slippery world and in the two without the rule."""
    points, pairs, expected = [], [], []
    for a, ma, b, mb, words in EDGES:
        if words == "end state":
            continue
        pairs += [[len(points), len(points) + 1], [len(points) + 1, len(points)]]
        expected += [words is None] * 2
        points += [(a, ma), (b, mb)]
    pairs = np.array(pairs)
    for world in (WORLD, NO_REGIONS, WALKABLE):
        p, modes, surface, can = _nodes(world, points)
        assert all(state_is_valid(world, SHAPE, q, m) for q, m in points)
        for allowed in (BOTH, (W,)):
            batch = batch_edge_validity(world, SHAPE, 20.0, allowed, p, modes, surface, can, pairs)
            single = [edge_rejection(world, SHAPE, 20.0, allowed, p[i], points[i][1], p[j], points[j][1]) is None for i, j in pairs]
            assert batch.tolist() == single, (allowed, [pairs[k].tolist() for k in np.flatnonzero(batch != np.array(single))])
    p, modes, surface, can = _nodes(WORLD, points)
    assert batch_edge_validity(WORLD, SHAPE, 20.0, BOTH, p, modes, surface, can, pairs).tolist() == expected
    # and an edge the other rules already reject stays rejected (too long; walking between two surfaces)
    for world in (WORLD, WALKABLE):
        extra = [((5.0, 10.0, 0.0), W), ((12.0, 10.0, 0.0), W), ((12.0, 9.0, 0.0), W)]
        p, modes, surface, can = _nodes(world, extra)
        assert batch_edge_validity(world, SHAPE, 5.0, BOTH, p, modes, surface, can, np.array([[0, 1], [1, 2]])).tolist() == [False, True]
    extra = [((12.0, 10.0, 0.0), W), ((14.0, 3.0, 1.0), W)]
    p, modes, surface, can = _nodes(WALKABLE, extra)
    assert batch_edge_validity(WALKABLE, SHAPE, 20.0, BOTH, p, modes, surface, can, np.array([[0, 1]])).tolist() == [False]
