import numpy as np
import pytest

from mmplan.config import RobotConfig, WorldConfig
from mmplan.modes import Mode
from mmplan.statespaces.robot import RobotShape
from mmplan.statespaces.sampler import MAX_ATTEMPTS_PER_NODE, draw_nodes
from mmplan.statespaces.validity import state_is_valid, state_rejection, states_valid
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


def _drawn_one_at_a_time(world, shape, n_walk, n_fly, rng):
    """The draws as a loop makes them: one candidate at a time from the stream (a surface by area and
    x, y on it; or x, y, z in the bounds), each checked by state_is_valid, until enough are valid or
    MAX_ATTEMPTS_PER_NODE per node are spent."""
    walk_r = shape.walk.turn_radius_m
    areas = np.array([s.area_m2(walk_r) for s in world.surfaces])
    positions, surfaces, attempts = [], [], 0
    if n_walk > 0 and areas.sum() > 0:
        budget = n_walk * MAX_ATTEMPTS_PER_NODE
        while len(positions) < n_walk and attempts < budget:
            attempts += 1
            s = world.surfaces[rng.choice(len(world.surfaces), p=areas / areas.sum())]
            p = np.array([rng.uniform(s.xy_min[0] + walk_r, s.xy_max[0] - walk_r), rng.uniform(s.xy_min[1] + walk_r, s.xy_max[1] - walk_r), s.z_m])
            if state_is_valid(world, shape, p, Mode.WALK):
                positions.append(p)
                surfaces.append(s.surface_id)
    n_walk_drawn = len(positions)
    lo = world.bounds_min_m + np.array([shape.fly.turn_radius_m, shape.fly.turn_radius_m, 0.0])
    hi = world.bounds_max_m - np.array([shape.fly.turn_radius_m, shape.fly.turn_radius_m, shape.fly.top_m])
    if n_fly > 0:
        budget = attempts + n_fly * MAX_ATTEMPTS_PER_NODE
        while len(positions) - n_walk_drawn < n_fly and attempts < budget:
            attempts += 1
            p = rng.uniform(lo, hi)
            if state_is_valid(world, shape, p, Mode.FLY):
                positions.append(p)
                surfaces.append(-1)
    return np.array(positions).reshape(-1, 3), np.array(surfaces, dtype=np.int64), rng.uniform(-np.pi, np.pi, size=len(positions)), attempts


# the ground all under one box: no walk node fits anywhere but on its top, and there only at its centre
CROWDED = World(WorldConfig.model_validate({"bounds": {"min": [0, 0, 0], "max": [6, 6, 3]}, "boxes": [{"center": [3, 3, 0.5], "size": [6, 6, 1], "walkable": True}, {"center": [3, 3, 2.0], "size": [5.0, 5.0, 2.0]}]}), 0.0)


# sixteen pillars, three of them low walkable ones of different heights: four surfaces, and about a third of
# the flying candidates valid, so that a batch falls short and the next one finds more than are still wanted
PILLARS = World(
    WorldConfig.model_validate(
        {
            "bounds": {"min": [0, 0, 0], "max": [20, 20, 8]},
            "boxes": [
                {"center": [2.5 + 5 * i, 2.5 + 5 * j, 1 + 0.5 * i if (i + j) % 5 == 0 else 4], "size": [2.5, 2.5, 2 + i if (i + j) % 5 == 0 else 8], "walkable": (i + j) % 5 == 0}
                for i in range(4)
                for j in range(4)
            ],
        }
    ),
    0.0,
)


@pytest.mark.parametrize(
    "world, n_walk, n_fly, seed",
    [(WORLD, 300, 200, 0), (WORLD, 1, 1, 5), (WORLD, 0, 40, 6), (WORLD, 40, 0, 7), (CROWDED, 3, 2, 8), (PILLARS, 300, 250, 2), (PILLARS, 40, 300, 3)],
)
def test_draws_checked_in_batches_are_the_draws_one_at_a_time(world, n_walk, n_fly, seed):
    """The same nodes, attempts and yaws as drawing and checking one candidate at a time, and the
    stream left where that leaves it; in the crowded world the attempts run out."""
    rng, reference_rng = np.random.default_rng(seed), np.random.default_rng(seed)
    nodes = draw_nodes(world, SHAPE, n_walk, n_fly, rng)
    positions, surfaces, yaws, attempts = _drawn_one_at_a_time(world, SHAPE, n_walk, n_fly, reference_rng)
    assert nodes.positions_m.tobytes() == positions.tobytes() and nodes.surface_ids.tolist() == surfaces.tolist()
    assert nodes.yaws_rad.tobytes() == yaws.tobytes() and nodes.attempts == attempts
    assert nodes.modes.tolist() == [Mode.WALK.index if s >= 0 else Mode.FLY.index for s in surfaces.tolist()]
    assert rng.random() == reference_rng.random()
    if world is CROWDED:
        assert len(nodes) < n_walk + n_fly and attempts == (n_walk + n_fly) * MAX_ATTEMPTS_PER_NODE


def test_states_checked_together_are_the_states_checked_one_by_one():
    """states_valid against state_is_valid on points in and around the bounds, on and off the surfaces,
    near box faces (where only fcl can tell), in both modes, and with slippery regions."""
    from tests.statespaces.test_slippery import WORLD as SLIPPERY

    rng = np.random.default_rng(9)
    for world in (WORLD, CROWDED, SLIPPERY):
        lo, hi = world.bounds_min_m, world.bounds_max_m
        free = rng.uniform(lo - 0.5, hi + 0.5, (1500, 3))
        k = rng.integers(0, len(world.surfaces), 1500)
        s_lo = np.array([s.xy_min for s in world.surfaces])[k] - 0.5
        s_hi = np.array([s.xy_max for s in world.surfaces])[k] + 0.5
        on = np.column_stack([rng.uniform(s_lo, s_hi), np.array([s.z_m for s in world.surfaces])[k]])
        face = world.box_center_m[rng.integers(0, world.n_boxes, 1500)] + rng.choice([-1, 1], (1500, 3)) * (world.box_half_m[0] + rng.uniform(0.2, 0.6, (1500, 3)))
        for points in (free, on, face):
            for mode in (Mode.WALK, Mode.FLY):
                want = [state_is_valid(world, SHAPE, q, mode) for q in points]
                got = states_valid(world, SHAPE, points, mode)
                assert got.dtype == bool and got.tolist() == want
    assert states_valid(WORLD, SHAPE, np.zeros((0, 3)), Mode.FLY).shape == (0,)


# bounds that start at a different place on each axis (each bound's own coordinate must be compared)
OFFSET = World(
    WorldConfig.model_validate(
        {"bounds": {"min": [-3, 2, -1], "max": [17, 25, 6]}, "boxes": [{"center": [12, 6, 0], "size": [8, 8, 2], "walkable": True}]}
    ),
    0.0,
)


@pytest.mark.parametrize("world", [WORLD, OFFSET], ids=["from_zero", "offset"])
def test_states_on_the_bounds_exactly_are_checked_together_as_one_by_one(world):
    """A base point exactly a turn radius inside the bounds or a surface's edges, at the floor's 1e-9 m
    tolerance, with its top at the ceiling or 1e-6 m above the ground is valid alone and in a batch,
    and one moved a hair beyond any one of them is not."""
    for mode in (Mode.WALK, Mode.FLY):
        body = SHAPE.body(mode)
        r = body.turn_radius_m
        lo, hi = world.bounds_min_m, world.bounds_max_m
        # the ground's 1e-6 m tolerance (exact in floats only about z = 0); the floor's 1e-9 m
        z_floor = (1e-6 if lo[2] == 0.0 else lo[2]) if mode is Mode.WALK else lo[2] - 1e-9
        z = lo[2] if mode is Mode.WALK else 3.0  # a flying body on the ground beside the platform would touch it
        on = [[lo[0] + r, lo[1] + r, z_floor], [lo[0] + r, hi[1] - r, z], [hi[0] - r, lo[1] + r, z]]
        down, up = -np.inf, np.inf
        below_floor = np.nextafter(z_floor, up if mode is Mode.WALK else down) if lo[2] == 0.0 or mode is Mode.FLY else lo[2] + 1.5e-6
        beyond = [(0, 0, np.nextafter(on[0][0], down)), (0, 1, np.nextafter(on[0][1], down)), (0, 2, below_floor), (1, 1, np.nextafter(on[1][1], up)), (2, 0, np.nextafter(on[2][0], up))]
        if mode is Mode.FLY:
            on.append([hi[0] - r, hi[1] - r, hi[2] - body.top_m])
            beyond.append((3, 2, on[3][2] + 1e-12))  # the next double up can still round to the ceiling when the top is added
        else:  # the platform's corners
            s = world.surfaces[1]
            on += [[s.xy_min[0] + r, s.xy_min[1] + r, s.z_m], [s.xy_max[0] - r, s.xy_max[1] - r, s.z_m]]
            beyond += [(3, 0, np.nextafter(on[3][0], down)), (3, 1, np.nextafter(on[3][1], down)), (4, 0, np.nextafter(on[4][0], up)), (4, 1, np.nextafter(on[4][1], up))]
        moved = []
        for k, axis, value in beyond:
            q = list(on[k])
            q[axis] = value
            moved.append(q)
        points = np.array(on + moved, dtype=float)
        want = [state_is_valid(world, SHAPE, q, mode) for q in points]
        assert want == [True] * len(on) + [False] * len(moved), (mode, want)
        assert states_valid(world, SHAPE, points, mode).tolist() == want


# a box off the ground, so that a flying body can touch it from below as well as from every side and above
FLOATING = World(WorldConfig.model_validate({"bounds": {"min": [0, 0, 0], "max": [10, 10, 8]}, "boxes": [{"center": [5, 5, 4], "size": [2, 2, 2]}]}), 0.0)


def test_states_half_a_millimetre_into_a_box_or_clear_of_it_are_checked_together_as_one_by_one():
    """states_valid asks fcl only about bodies whose bounds come near a box's: a flying body half a
    millimetre into a box's side, top or underside collides alone and in a batch; half a millimetre
    clear of it does not."""
    body = SHAPE.body(Mode.FLY)
    r, d = body.turn_radius_m, 0.5e-3
    points = []
    for depth in (d, -d):  # into the box, clear of it
        points += [
            [4.0 - r + depth, 5.0, 3.5],  # the x sides at 4 and 6
            [6.0 + r - depth, 5.0, 3.5],
            [5.0, 4.0 - r + depth, 3.5],  # the y sides
            [5.0, 6.0 + r - depth, 3.5],
            [5.0, 5.0, 5.0 - body.clearance_m - depth],  # the body's bottom on the top at z = 5
            [5.0, 5.0, 3.0 - body.top_m + depth],  # its top under the underside at z = 3
        ]
    points = np.array(points)
    want = [state_is_valid(FLOATING, SHAPE, q, Mode.FLY) for q in points]
    assert want == [False] * 6 + [True] * 6
    assert states_valid(FLOATING, SHAPE, points, Mode.FLY).tolist() == want


def test_a_walk_state_whose_body_would_reach_the_ceiling_is_invalid_in_a_batch_too():
    low = World(WorldConfig.model_validate({"bounds": {"min": [0, 0, 0], "max": [10, 10, 2.3]}, "boxes": [{"center": [5, 5, 1], "size": [4, 4, 2], "walkable": True}]}), 0.0)
    points = np.array([[5.0, 5.0, 2.0], [1.0, 1.0, 0.0]])  # on the platform, under the 0.3 m ceiling; on the ground
    want = [state_is_valid(low, SHAPE, q, Mode.WALK) for q in points]
    assert SHAPE.walk.top_m > 0.3 and want == [False, True]
    assert states_valid(low, SHAPE, points, Mode.WALK).tolist() == want
