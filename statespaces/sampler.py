"""Where roadmap nodes may be: the paper's Algorithm 1 node draws.

N_w walking nodes are drawn uniformly over the walkable area — a surface
(ground or platform top, each shrunk by the walking body's turn radius) is
chosen with probability proportional to its area, then a point uniformly on
it, rejected if the body collides (obstacle footprints) — so the density per
square metre is the same everywhere.  N_f flying nodes are drawn uniformly
in the free volume above the ground (rejection sampling of the bounds).

All draws come from one seeded numpy Generator up front; OMPL's PRM then
takes them one by one from ``NodeSetSampler``, so a seed fixes the roadmap.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import ompl.base as ob

from mmplan.modes import Mode
from mmplan.world import World
from mmplan.statespaces.robot import RobotShape
from mmplan.statespaces.space import write_state
from mmplan.statespaces.validity import states_valid

MAX_ATTEMPTS_PER_NODE = 200


@dataclass(frozen=True)
class NodeSet:
    positions_m: np.ndarray  # (n, 3) base points
    yaws_rad: np.ndarray  # (n,)
    modes: np.ndarray  # (n,) Mode.index
    surface_ids: np.ndarray  # (n,) surface of a walk node, -1 for fly nodes
    attempts: int  # candidate draws, accepted or not

    def __len__(self) -> int:
        return len(self.positions_m)

    def count(self, mode: Mode) -> int:
        return int(np.count_nonzero(self.modes == mode.index))


def draw_nodes(world: World, shape: RobotShape, n_walk: int, n_fly: int, rng: np.random.Generator) -> NodeSet:
    """Draw ``n_walk`` valid walk nodes and ``n_fly`` valid fly nodes (fewer only if the space is nearly full).

    Candidates are drawn one at a time as far as the seeded stream goes (a walk one: a surface by
    area, then x and y on it; a fly one: x, y, z in the bounds; each until one is valid or the
    attempts run out), but checked in batches: each batch takes its uniforms from the stream in
    that order, and the stream is wound back to just after the last candidate used."""
    walk_r = shape.walk.turn_radius_m
    areas = np.array([s.area_m2(walk_r) for s in world.surfaces])
    positions, surfaces, attempts = [np.zeros((0, 3))], [np.zeros(0, np.int64)], 0
    n_walk_drawn = 0
    if n_walk > 0 and areas.sum() > 0:
        prob = areas / areas.sum()
        cdf = prob.cumsum()  # how Generator.choice(p=prob) turns one uniform into a surface
        cdf /= cdf[-1]
        x_lo, x_hi = (np.array([s.xy_min[0] + walk_r for s in world.surfaces]), np.array([s.xy_max[0] - walk_r for s in world.surfaces]))
        y_lo, y_hi = (np.array([s.xy_min[1] + walk_r for s in world.surfaces]), np.array([s.xy_max[1] - walk_r for s in world.surfaces]))
        z = np.array([s.z_m for s in world.surfaces])
        ids = np.array([s.surface_id for s in world.surfaces], dtype=np.int64)

        def walk_candidates(u):
            k = cdf.searchsorted(u[:, 0], side="right")
            # Generator.uniform(lo, hi) is lo + (hi - lo) * u
            return np.column_stack([x_lo[k] + (x_hi[k] - x_lo[k]) * u[:, 1], y_lo[k] + (y_hi[k] - y_lo[k]) * u[:, 2], z[k]]), ids[k]

        got, attempts = _draw(world, shape, Mode.WALK, rng, walk_candidates, n_walk, n_walk * MAX_ATTEMPTS_PER_NODE, 0)
        positions.append(got[0])
        surfaces.append(got[1])
        n_walk_drawn = len(got[0])
    fly = shape.fly
    lo = world.bounds_min_m + np.array([fly.turn_radius_m, fly.turn_radius_m, 0.0])
    hi = world.bounds_max_m - np.array([fly.turn_radius_m, fly.turn_radius_m, fly.top_m])
    if n_fly > 0 and np.all(hi > lo):
        got, attempts = _draw(world, shape, Mode.FLY, rng, lambda u: (lo + (hi - lo) * u, np.full(len(u), -1, np.int64)), n_fly, attempts + n_fly * MAX_ATTEMPTS_PER_NODE, attempts)
        positions.append(got[0])
        surfaces.append(got[1])
    positions_m, surface_ids = np.concatenate(positions), np.concatenate(surfaces)
    n = len(positions_m)
    modes = np.array([Mode.WALK.index] * n_walk_drawn + [Mode.FLY.index] * (n - n_walk_drawn), dtype=np.int64)
    return NodeSet(
        positions_m=positions_m,
        yaws_rad=rng.uniform(-np.pi, np.pi, size=n),
        modes=modes,
        surface_ids=surface_ids,
        attempts=attempts,
    )


def _draw(world: World, shape: RobotShape, mode: Mode, rng: np.random.Generator, candidates, wanted: int, budget: int, attempts: int):
    """((points, surface ids) of the first ``wanted`` valid candidates, the attempts count after
    them), as a loop drawing and checking one candidate (three uniforms) at a time until ``wanted``
    are valid or ``attempts`` reaches ``budget`` would find them, leaving the stream where it would."""
    points, ids = [np.zeros((0, 3))], [np.zeros(0, np.int64)]
    found = 0
    while found < wanted and attempts < budget:
        count = min(budget - attempts, 2 * (wanted - found) + 64)
        state = rng.bit_generator.state
        p, sid = candidates(rng.random((count, 3)))
        valid = np.flatnonzero(states_valid(world, shape, p, mode))[: wanted - found]
        used = count if len(valid) < wanted - found else int(valid[-1]) + 1
        if used < count:  # wind the stream back to just after the last candidate used
            rng.bit_generator.state = state
            rng.random((used, 3))
        attempts += used
        found += len(valid)
        points.append(p[valid])
        ids.append(sid[valid])
    return (np.concatenate(points), np.concatenate(ids)), attempts


class NodeFeed:
    """The node set PRM takes its milestones from, in order; ``extend`` appends more (improvement
    rounds), ``restart`` starts over with another set (PRM's graph cleared and built again).

    Shared by every sampler OMPL allocates (PRM re-allocates its sampler whenever it is set up
    again), so the sequence continues across them."""

    def __init__(self, nodes: NodeSet):
        self.nodes = nodes
        self.next = 0

    def extend(self, more: NodeSet) -> None:
        n = self.nodes
        self.nodes = NodeSet(
            np.concatenate([n.positions_m, more.positions_m]),
            np.concatenate([n.yaws_rad, more.yaws_rad]),
            np.concatenate([n.modes, more.modes]),
            np.concatenate([n.surface_ids, more.surface_ids]),
            n.attempts + more.attempts,
        )

    def restart(self, nodes: NodeSet) -> None:
        self.nodes = nodes
        self.next = 0

    @property
    def exhausted(self) -> bool:
        return self.next >= len(self.nodes)


class NodeSetSampler(ob.ValidStateSampler):
    """OMPL ValidStateSampler that hands out a NodeFeed's nodes in order, then reports exhaustion."""

    def __init__(self, si: ob.SpaceInformation, feed: NodeFeed):
        super().__init__(si)
        self.setName("mm_prm_nodes")
        self._feed = feed

    def sample(self, state) -> bool:
        feed = self._feed
        if feed.exhausted:
            return False
        i = feed.next
        feed.next += 1
        n = feed.nodes
        write_state(state, n.positions_m[i], n.yaws_rad[i], Mode.from_index(n.modes[i]))
        return True

    def sampleNear(self, state, near, distance) -> bool:
        # PRM's expansion step asks for this; the roadmap is exactly the drawn node set.
        return False
