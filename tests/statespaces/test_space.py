import math

import numpy as np
import ompl.base as ob
import pytest

from mmplan.config import WorldConfig
from mmplan.modes import Mode
from mmplan.statespaces.space import NON_POSITION_DISTANCE_MAX, make_state_space, read_state, write_state
from mmplan.world import World

WORLD = World(WorldConfig.model_validate({"bounds": {"min": [0, 0, 0], "max": [20, 20, 8]}}), 0.0)


def test_ompl_sanity_checks_pass():
    space = make_state_space(WORLD)
    space.setup()
    # OMPL's defaults: zero = double epsilon, eps = float epsilon, every check flag set;
    # it raises on any violated axiom (distance, symmetry, triangle inequality, interpolation, bounds)
    space.sanityChecks(float(np.finfo(float).eps), float(np.finfo(np.float32).eps), 0xFF)


@pytest.mark.parametrize("mode", list(Mode))
def test_write_then_read_round_trips(mode):
    space = make_state_space(WORLD)
    s = space.allocState()
    write_state(s, [1.5, 2.5, 3.5], 2.0, mode)
    p, yaw, m = read_state(s)
    assert p.tolist() == [1.5, 2.5, 3.5] and m is mode
    assert math.isclose(yaw, 2.0, abs_tol=1e-12)
    r = s[0].rotation()
    # roll and pitch are zero: the rotation axis is +z
    assert abs(r.x) < 1e-15 and abs(r.y) < 1e-15


def test_distance_is_positional_up_to_a_small_bound():
    space = make_state_space(WORLD)
    rng = np.random.default_rng(1)
    a, b = space.allocState(), space.allocState()
    for _ in range(200):
        pa, pb = rng.uniform(0, 8, 3), rng.uniform(0, 8, 3)
        write_state(a, pa, rng.uniform(-math.pi, math.pi), Mode.WALK)
        write_state(b, pb, rng.uniform(-math.pi, math.pi), list(Mode)[rng.integers(2)])
        d = space.distance(a, b)
        euclid = float(np.linalg.norm(pa - pb))
        assert euclid - 1e-12 <= d <= euclid + NON_POSITION_DISTANCE_MAX + 1e-12
    # states that differ only in mode or heading are still apart
    write_state(a, [1, 1, 1], 0.0, Mode.WALK)
    write_state(b, [1, 1, 1], 0.0, Mode.FLY)
    assert space.distance(a, b) > 0
    write_state(b, [1, 1, 1], 1.0, Mode.WALK)
    assert space.distance(a, b) > 0
    assert isinstance(space, ob.CompoundStateSpace)
