"""Walking per surface: a walk segment split over the world's friction regions.

The regions (``mmplan.world.walk_regions``: the ground, its patches, walkable box tops) each
carry a walking-time factor (the planner's walk speed over the calibrated trot speed there;
infinite where no trot holds).  A walk edge a -> b stays at one height; along it, the region
under each point is the highest containing it at most ``ABOVE_M`` above the walk height (the
later at equal height: a patch over the ground) -- the ROM's ground model's rule.  The edge
then pays ``walk_power_W * sum_k d_k f_k / walk_speed_mps`` and takes ``sum_k d_k f_k /
walk_speed_mps``.  Pure numpy; no OMPL.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

ABOVE_M = 0.05  # m, as mmplan.world.region_under


def _crossings(r, a: np.ndarray, b: np.ndarray) -> list[float]:
    """Parameters t in (0, 1) where the segment's xy crosses the rectangle's edges."""
    out = []
    d = b - a
    for k, (lo, hi) in enumerate(((r.xy_min[0], r.xy_max[0]), (r.xy_min[1], r.xy_max[1]))):
        if d[k] != 0.0:
            for edge in (lo, hi):
                t = (edge - a[k]) / d[k]
                if 0.0 < t < 1.0:
                    out.append(float(t))
    return out


def _region_at(regions: Sequence, p: np.ndarray) -> int:
    best, z_best = -1, -math.inf
    for k, r in enumerate(regions):
        if r.xy_min[0] <= p[0] <= r.xy_max[0] and r.xy_min[1] <= p[1] <= r.xy_max[1] and r.z_m <= p[2] + ABOVE_M and r.z_m >= z_best:
            best, z_best = k, r.z_m
    return best


def walk_pieces(regions: Sequence, p_a_m, p_b_m) -> list[tuple[int, float]]:
    """[(region index, length m)] of the walk segment a -> b, in order (-1: no region under it)."""
    a, b = np.asarray(p_a_m, float), np.asarray(p_b_m, float)
    length = float(np.linalg.norm(b - a))
    ts = sorted({0.0, 1.0, *(t for r in regions for t in _crossings(r, a, b))})
    pieces: list[tuple[int, float]] = []
    for t0, t1 in zip(ts[:-1], ts[1:]):
        k = _region_at(regions, a + (b - a) * (0.5 * (t0 + t1)))
        piece = (t1 - t0) * length
        if pieces and pieces[-1][0] == k:
            pieces[-1] = (k, pieces[-1][1] + piece)
        else:
            pieces.append((k, piece))
    return pieces


def walk_factor(regions: Sequence, p_a_m, p_b_m) -> float:
    """Walking time of a -> b over the time at the planner's walk speed (inf: an unwalkable piece)."""
    if not regions:
        return 1.0
    pieces = walk_pieces(regions, p_a_m, p_b_m)
    total = sum(d for _, d in pieces)
    if total <= 0.0:
        k = _region_at(regions, np.asarray(p_a_m, float))
        return regions[k].speed_factor if k >= 0 else 1.0
    return sum(d * (regions[k].speed_factor if k >= 0 else 1.0) for k, d in pieces) / total


def walk_factors(regions: Sequence, p_a_m: np.ndarray, p_b_m: np.ndarray) -> np.ndarray:
    """``walk_factor`` of every edge (m,) of (m, 3) end points; all 1 when every region costs the same."""
    a, b = np.asarray(p_a_m, float).reshape(-1, 3), np.asarray(p_b_m, float).reshape(-1, 3)
    if not regions or all(r.speed_factor == 1.0 for r in regions):
        return np.ones(len(a))
    return np.array([walk_factor(regions, pa, pb) for pa, pb in zip(a, b)])


def cheapest_walk_factor(regions: Sequence) -> float:
    """The cheapest walking anywhere in the world (the A* heuristic's, so it stays admissible)."""
    walkable = [r.speed_factor for r in regions if r.walkable]
    return min(walkable) if walkable else 1.0


def unwalkable_under(regions: Sequence, p_m) -> str | None:
    """Name of the unwalkable region a walk state at p stands on, or None."""
    k = _region_at(regions, np.asarray(p_m, float))
    return regions[k].name if k >= 0 and not regions[k].walkable else None
