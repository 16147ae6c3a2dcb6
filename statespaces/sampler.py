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
from mmplan.statespaces.validity import state_is_valid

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
    """Draw ``n_walk`` valid walk nodes and ``n_fly`` valid fly nodes (fewer only if the space is nearly full)."""
    walk_r = shape.walk.turn_radius_m
    areas = np.array([s.area_m2(walk_r) for s in world.surfaces])
    positions, surfaces, attempts = [], [], 0
    if n_walk > 0 and areas.sum() > 0:
        prob = areas / areas.sum()
        budget = n_walk * MAX_ATTEMPTS_PER_NODE
        while len(positions) < n_walk and attempts < budget:
            attempts += 1
            s = world.surfaces[rng.choice(len(world.surfaces), p=prob)]
            x = rng.uniform(s.xy_min[0] + walk_r, s.xy_max[0] - walk_r)
            y = rng.uniform(s.xy_min[1] + walk_r, s.xy_max[1] - walk_r)
            p = np.array([x, y, s.z_m])
            if state_is_valid(world, shape, p, Mode.WALK):
                positions.append(p)
                surfaces.append(s.surface_id)
    n_walk_drawn = len(positions)
    fly = shape.fly
    lo = world.bounds_min_m + np.array([fly.turn_radius_m, fly.turn_radius_m, 0.0])
    hi = world.bounds_max_m - np.array([fly.turn_radius_m, fly.turn_radius_m, fly.top_m])
    if n_fly > 0 and np.all(hi > lo):
        budget = attempts + n_fly * MAX_ATTEMPTS_PER_NODE
        while len(positions) - n_walk_drawn < n_fly and attempts < budget:
            attempts += 1
            p = rng.uniform(lo, hi)
            if state_is_valid(world, shape, p, Mode.FLY):
                positions.append(p)
                surfaces.append(-1)
    n = len(positions)
    modes = np.array([Mode.WALK.index] * n_walk_drawn + [Mode.FLY.index] * (n - n_walk_drawn), dtype=np.int64)
    return NodeSet(
        positions_m=np.array(positions, dtype=float).reshape(-1, 3),
        yaws_rad=rng.uniform(-np.pi, np.pi, size=n),
        modes=modes,
        surface_ids=np.array(surfaces, dtype=np.int64),
        attempts=attempts,
    )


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
