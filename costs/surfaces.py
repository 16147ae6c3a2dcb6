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


def _segment_hits_rect(a: np.ndarray, b: np.ndarray, lo: tuple[float, float], hi: tuple[float, float]) -> bool:
    """The xy segment a -> b meets the closed rectangle [lo, hi] (Liang-Barsky clipping)."""
    t0, t1 = 0.0, 1.0
    for k in range(2):
        d = b[k] - a[k]
        for p, q in ((-d, a[k] - lo[k]), (d, hi[k] - a[k])):
            if p == 0.0:
                if q < 0.0:
                    return False
            else:
                t = q / p
                if p < 0.0:
                    t0 = max(t0, t)
                else:
                    t1 = min(t1, t)
                if t0 > t1:
                    return False
    return True


def unwalkable_near(regions: Sequence, p_a_m, p_b_m, margin_m: float) -> str | None:
    """Name of an unwalkable region at the walk height that the walk segment a -> b (a state: a = b)
    comes within ``margin_m`` of (the walking body's turn radius: its feet must stay off it), or None."""
    a, b = np.asarray(p_a_m, float), np.asarray(p_b_m, float)
    for r in regions:
        if r.walkable or abs(r.z_m - a[2]) > ABOVE_M:
            continue
        lo, hi = (r.xy_min[0] - margin_m, r.xy_min[1] - margin_m), (r.xy_max[0] + margin_m, r.xy_max[1] + margin_m)
        if _segment_hits_rect(a, b, lo, hi):
            return r.name
    return None


def path_time_s(model, positions_m: np.ndarray, modes: np.ndarray) -> tuple[float, float]:
    """(walk, transformation) time in s of a waypoint sequence at the planner's speeds: walking
    each piece at its surface's trot (``walk_factor``), transition_time_s a change.  The flight
    time is the energy breakdown's ``fly_s`` (the flight controller's reference)."""
    from mmplan.costs.energy import edge_walks

    p = np.asarray(positions_m, float).reshape(-1, 3)
    m = np.asarray(modes).reshape(-1)
    if len(p) < 2:
        return 0.0, 0.0
    c = model.config
    d = np.linalg.norm(np.diff(p, axis=0), axis=1)
    walking = edge_walks(m[:-1], m[1:])
    factors = walk_factors(model.walk_regions, p[:-1][walking], p[1:][walking])
    walk_s = float(np.sum(d[walking] * factors)) / c.walk_speed_mps
    return walk_s, c.transition_time_s * int(np.count_nonzero(m[:-1] != m[1:]))
