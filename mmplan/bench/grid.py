"""The paper's uniform-grid baseline (Table I) as a node set for the same planner.

Nodes sit on a lattice of ``spacing_m`` (0.25 m in the paper) anchored at the
world's lower corner, so any start or goal whose coordinates are multiples of
the spacing (those of configs/env_*.yaml are) falls on a node:

- walk nodes: every lattice point (x, y) on each walkable surface (the ground
  and every platform top) at that surface's height, kept when
  ``state_is_valid`` accepts the walking body there;
- fly nodes: every lattice point (x, y, z) with z strictly above the ground
  (the paper's z > 0, z ≠ z_GND) up to ``z_max_m`` (default: the world's top),
  kept when ``state_is_valid`` accepts the flying body there and no walk node
  occupies the same point (a platform top) — the planner's edge table keys
  nodes by position, so two nodes may not share one.

The planner then connects every pair of nodes closer than its radius with the
same validity rules, energy and A* as the MM-PRM.  ``GRID_RADIUS_FACTOR``
chooses 26-connectivity: radius √3·spacing (plus a margin) links each node to
its face, edge and corner neighbours; √2·spacing would drop the corner
diagonals and lengthen every path that climbs while it crosses the floor.
"""

from __future__ import annotations

import math
from typing import Iterable, Optional

import numpy as np

from mmplan.modes import Mode
from mmplan.statespaces.robot import RobotShape
from mmplan.statespaces.sampler import NodeSet
from mmplan.statespaces.validity import state_is_valid
from mmplan.world import World

PAPER_SPACING_M = 0.25
# √3 reaches the corner diagonals of the lattice cube (26-connectivity); the
# 1e-6 relative margin keeps exact lattice distances inside the radius.
GRID_RADIUS_FACTOR = math.sqrt(3.0) * (1.0 + 1e-6)


def grid_radius_m(spacing_m: float = PAPER_SPACING_M) -> float:
    """Connection radius for a 26-connected lattice of ``spacing_m``."""
    return GRID_RADIUS_FACTOR * spacing_m


def _axis(lo_m: float, hi_m: float, spacing_m: float) -> np.ndarray:
    """Lattice coordinates k·spacing in [lo, hi] (the lattice anchored at 0 of the world frame)."""
    first = math.ceil(lo_m / spacing_m - 1e-9)
    last = math.floor(hi_m / spacing_m + 1e-9)
    return np.arange(first, last + 1, dtype=float) * spacing_m


def grid_nodes(
    world: World,
    shape: RobotShape,
    spacing_m: float = PAPER_SPACING_M,
    z_max_m: Optional[float] = None,
    modes: Iterable[Mode] = (Mode.WALK, Mode.FLY),
) -> NodeSet:
    """All valid lattice nodes of the world (walk nodes first, then fly nodes).

    ``z_max_m`` limits the fly layers to base heights ≤ z_max_m (a flight
    band); None grids the whole volume.  ``attempts`` counts the lattice
    points tested.
    """
    if spacing_m <= 0:
        raise ValueError(f"spacing_m must be > 0, got {spacing_m}")
    modes = tuple(modes)
    positions: list[np.ndarray] = []
    surfaces: list[int] = []
    attempts = 0
    if Mode.WALK in modes:
        r = shape.walk.turn_radius_m
        for s in world.surfaces:
            xs = _axis(s.xy_min[0] + r, s.xy_max[0] - r, spacing_m)
            ys = _axis(s.xy_min[1] + r, s.xy_max[1] - r, spacing_m)
            for x in xs:
                for y in ys:
                    attempts += 1
                    p = np.array([x, y, s.z_m])
                    # a point on this surface may be claimed by a higher one
                    # (surface_under returns the first match): keep it once.
                    under = world.surface_under(p, margin_m=r)
                    if under is None or under.surface_id != s.surface_id:
                        continue
                    if state_is_valid(world, shape, p, Mode.WALK):
                        positions.append(p)
                        surfaces.append(s.surface_id)
    n_walk = len(positions)
    if Mode.FLY in modes:
        fly = shape.fly
        lo, hi = world.bounds_min_m, world.bounds_max_m
        top = hi[2] - fly.top_m if z_max_m is None else min(z_max_m, hi[2] - fly.top_m)
        xs = _axis(lo[0] + fly.turn_radius_m, hi[0] - fly.turn_radius_m, spacing_m)
        ys = _axis(lo[1] + fly.turn_radius_m, hi[1] - fly.turn_radius_m, spacing_m)
        zs = _axis(lo[2], top, spacing_m)
        zs = zs[zs > lo[2] + 1e-9]
        taken = {tuple(p) for p in positions}
        for z in zs:
            for x in xs:
                for y in ys:
                    attempts += 1
                    p = np.array([x, y, z])
                    if tuple(p) in taken:
                        continue
                    if state_is_valid(world, shape, p, Mode.FLY):
                        positions.append(p)
                        surfaces.append(-1)
    n = len(positions)
    modes_arr = np.array([Mode.WALK.index] * n_walk + [Mode.FLY.index] * (n - n_walk), dtype=np.int64)
    return NodeSet(
        positions_m=np.array(positions, dtype=float).reshape(-1, 3),
        yaws_rad=np.zeros(n),
        modes=modes_arr,
        surface_ids=np.array(surfaces, dtype=np.int64),
        attempts=attempts,
    )
