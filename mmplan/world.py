"""The world: axis-aligned boxes in a bounded volume above flat ground.

Knows geometry only — boxes, walkable surfaces, an fcl collision manager and
an exact vectorised sweep test — and nothing about OMPL or costs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import fcl
import numpy as np

from mmplan.config import WorldConfig

GROUND_SURFACE_ID = 0


@dataclass(frozen=True)
class Surface:
    """A flat, walkable rectangle: the ground (id 0) or a platform top (id >= 1)."""

    surface_id: int
    z_m: float
    xy_min: tuple[float, float]
    xy_max: tuple[float, float]
    box_index: int | None  # index into World.boxes, None for the ground

    @property
    def name(self) -> str:
        return "ground" if self.box_index is None else f"platform top of box {self.box_index}"

    def area_m2(self, margin_m: float) -> float:
        """Area of the rectangle shrunk by ``margin_m`` on every side (0 if nothing is left)."""
        dx = self.xy_max[0] - self.xy_min[0] - 2 * margin_m
        dy = self.xy_max[1] - self.xy_min[1] - 2 * margin_m
        return max(dx, 0.0) * max(dy, 0.0)

    def contains_xy(self, x: float, y: float, margin_m: float) -> bool:
        return (
            self.xy_min[0] + margin_m <= x <= self.xy_max[0] - margin_m
            and self.xy_min[1] + margin_m <= y <= self.xy_max[1] - margin_m
        )


class World:
    """Boxes (``box_center_m``, ``box_half_m``: (n, 3)), bounds and walkable surfaces.

    ``margin_m`` inflates every box for collision checking — sideways and
    downwards, and upwards too unless its top is walkable — so a path keeps
    that clearance from obstacles.  A walkable box keeps its top where it is,
    so standing and landing on it stay possible, and gets a rim instead: its
    side inflation (a band ``margin_m`` wide around its top) rises
    ``margin_m`` above the top, so a flight onto the platform clears its edge
    by the margin too.  The rim is four extra collision boxes after the
    configured ones (``box_source`` maps every collision box to its
    configured box).  Walkable surfaces keep their true extents.
    """

    @staticmethod
    def from_experiment(experiment) -> "World":
        """The world of an experiment, inflated by its robot's safety margin, with its walk regions."""
        return World(experiment.world, experiment.robot.safety_margin_m, walk_regions(experiment))

    def __init__(self, config: WorldConfig, margin_m: float, regions: tuple["FrictionRegion", ...] = ()):
        """``regions``: the surfaces' friction and walking cost (``walk_regions``); () prices every
        surface alike and lets the robot walk everywhere (a world without friction data)."""
        self.config = config
        self.margin_m = float(margin_m)
        self.walk_regions = tuple(regions)
        self.bounds_min_m = np.array(config.bounds.min, dtype=float)
        self.bounds_max_m = np.array(config.bounds.max, dtype=float)
        center = np.array([b.center for b in config.boxes], dtype=float).reshape(-1, 3)
        half = np.array([b.size for b in config.boxes], dtype=float).reshape(-1, 3) / 2.0
        self.box_walkable = np.array([b.walkable for b in config.boxes], dtype=bool)
        lo = center - half - self.margin_m
        hi = center + half + np.where(self.box_walkable[:, None], [self.margin_m, self.margin_m, 0.0], self.margin_m)
        source = list(range(len(lo)))
        rims_lo, rims_hi = [], []
        if self.margin_m > 0:
            for i in np.flatnonzero(self.box_walkable):
                top, m = hi[i, 2], self.margin_m
                (x0, y0), (x1, y1) = lo[i, :2], hi[i, :2]
                for rlo, rhi in (
                    ((x0, y0, top), (x0 + m, y1, top + m)),
                    ((x1 - m, y0, top), (x1, y1, top + m)),
                    ((x0 + m, y0, top), (x1 - m, y0 + m, top + m)),
                    ((x0 + m, y1 - m, top), (x1 - m, y1, top + m)),
                ):
                    rims_lo.append(rlo)
                    rims_hi.append(rhi)
                    source.append(int(i))
        if rims_lo:
            lo = np.vstack([lo, rims_lo])
            hi = np.vstack([hi, rims_hi])
        self.box_source = np.array(source, dtype=np.int64)
        self.box_center_m = (lo + hi) / 2.0
        self.box_half_m = (hi - lo) / 2.0
        # the boxes' bounds as every broad phase takes them (centre -/+ half), computed once, and per box
        # for one edge at a time in a world of few boxes
        self.box_lo_m, self.box_hi_m = self.box_center_m - self.box_half_m, self.box_center_m + self.box_half_m
        self._box_rows = list(zip(self.box_lo_m.tolist(), self.box_hi_m.tolist(), self.box_center_m.tolist(), self.box_half_m.tolist()))
        ground = Surface(
            GROUND_SURFACE_ID,
            float(self.bounds_min_m[2]),
            (float(self.bounds_min_m[0]), float(self.bounds_min_m[1])),
            (float(self.bounds_max_m[0]), float(self.bounds_max_m[1])),
            None,
        )
        platforms = []
        for i in np.flatnonzero(self.box_walkable):
            lo = center[i] - half[i]
            hi = center[i] + half[i]
            platforms.append(Surface(len(platforms) + 1, float(hi[2]), (float(lo[0]), float(lo[1])), (float(hi[0]), float(hi[1])), int(i)))
        self.surfaces: tuple[Surface, ...] = (ground, *platforms)

    @property
    def n_boxes(self) -> int:
        return len(self.box_center_m)

    @cached_property
    def collision_manager(self) -> fcl.DynamicAABBTreeCollisionManager:
        """fcl broad-phase manager over every box (built on first use)."""
        manager = fcl.DynamicAABBTreeCollisionManager()
        self._fcl_objects = [
            fcl.CollisionObject(fcl.Box(*(2 * h)), fcl.Transform(c))
            for c, h in zip(self.box_center_m, self.box_half_m)
        ]
        manager.registerObjects(self._fcl_objects)
        manager.setup()
        return manager

    def collides(self, obj: fcl.CollisionObject) -> bool:
        """True if an fcl object overlaps any box."""
        if self.n_boxes == 0:
            return False
        data = fcl.CollisionData(request=fcl.CollisionRequest())
        self.collision_manager.collide(obj, data, fcl.defaultCollisionCallback)
        return bool(data.result.is_collision)

    def surface_under(self, p_m: np.ndarray, margin_m: float, tol_m: float = 1e-6) -> Surface | None:
        """The walkable surface a base point stands on (z within ``tol_m``), its xy at least ``margin_m`` inside."""
        x, y, z = (float(v) for v in p_m)
        for surface in self.surfaces:
            if abs(z - surface.z_m) <= tol_m and surface.contains_xy(x, y, margin_m):
                return surface
        return None

    def walkable_area_m2(self, turn_radius_m: float) -> float:
        """Area walk nodes can stand on: every surface shrunk by the turn radius, less the
        footprints of the boxes standing on the ground (overlaps counted twice)."""
        area = sum(s.area_m2(turn_radius_m) for s in self.surfaces)
        ground_z = self.bounds_min_m[2]
        for b in self.config.boxes:
            if b.center[2] - b.size[2] / 2 <= ground_z + 1e-9:
                area -= b.size[0] * b.size[1]
        return max(area, 0.0)

    def free_volume_m3(self) -> float:
        """Bounds volume less the boxes' (true, clipped to the bounds) volumes; overlaps counted twice."""
        center = np.array([b.center for b in self.config.boxes], dtype=float).reshape(-1, 3)
        half = np.array([b.size for b in self.config.boxes], dtype=float).reshape(-1, 3) / 2
        lo = np.maximum(center - half, self.bounds_min_m)
        hi = np.minimum(center + half, self.bounds_max_m)
        boxes = float(np.prod(np.clip(hi - lo, 0.0, None), axis=1).sum())
        return max(float(np.prod(self.bounds_max_m - self.bounds_min_m)) - boxes, 0.0)

    def box_label(self, index: int) -> str:
        """Name of a collision box (a rim is named after its walkable box)."""
        index = int(self.box_source[index])
        name = self.config.boxes[index].name
        return f"box {index} ({name})" if name else f"box {index}"

    def boxes_overlapping_cylinder(self, xy_m, radius_m: float, z_lo_m: float, z_hi_m: float) -> list[int]:
        """Collision-box indices an upright cylinder overlaps (for messages; fcl decides validity)."""
        if self.n_boxes == 0:
            return []
        lo, hi = self.box_lo_m, self.box_hi_m
        nearest = np.clip(np.asarray(xy_m, dtype=float)[:2], lo[:, :2], hi[:, :2])
        planar = np.linalg.norm(nearest - np.asarray(xy_m, dtype=float)[:2], axis=1) < radius_m
        vertical = (lo[:, 2] < z_hi_m) & (hi[:, 2] > z_lo_m)
        return [int(i) for i in np.flatnonzero(planar & vertical)]


def swept_boxes_collide(
    world: World,
    a_m: np.ndarray,
    b_m: np.ndarray,
    half_length_m: float,
    half_width_m: float,
    z_bottom_m: float,
    height_m: float,
    chunk: int = 65536,
) -> np.ndarray:
    """Exact test of a translating, heading-aligned robot box against the world's boxes.

    The robot box has half extents (half_length, half_width) about its base
    point, its long axis along the edge's horizontal direction
    u = (b - a)_xy / |(b - a)_xy| (u = +x when the edge is vertical), and spans
    z in [p_z + z_bottom, p_z + z_bottom + height].  Translating it from a to b
    sweeps the convex hull of its two end copies, which meets an obstacle O iff
    the base-point segment meets the Minkowski sum O ⊕ (−B).  For upright boxes
    that sum is an octagonal prism: the xy half-planes have the normals
    ±x, ±y, ±u, ±w (w ⟂ u) with support h(n) = n·o + |n_x| h_x + |n_y| h_y +
    |n·u| L/2 + |n·w| W/2, and z lies in [o_z − h_z − z_bottom − height,
    o_z + h_z − z_bottom].  Cyrus–Beck clipping of the segment against those
    ten half-spaces gives the answer; only overlap of positive length (open
    interiors) counts, so touching is not a collision.

    Broad phase: only (edge, box) pairs whose axis-aligned bounds overlap reach
    the exact test (``overlapping_pairs``); the robot's bound uses its
    turn radius, which contains the rotated body, so no hit is lost.

    ``a_m``, ``b_m``: (m, 3) base points.  Returns (m,) bool.
    """
    a_m = np.asarray(a_m, dtype=float).reshape(-1, 3)
    b_m = np.asarray(b_m, dtype=float).reshape(-1, 3)
    out = np.zeros(len(a_m), dtype=bool)
    if world.n_boxes == 0 or len(a_m) == 0:
        return out
    reach = float(np.hypot(half_length_m, half_width_m)) + _BOUND_PAD_M
    box_lo, box_hi = world.box_lo_m, world.box_hi_m
    if len(a_m) == 1:
        # one edge (path refinement asks one at a time): plain floats beat numpy's per-call overhead
        a, b = a_m[0].tolist(), b_m[0].tolist()
        x0, x1 = (a[0], b[0]) if a[0] < b[0] else (b[0], a[0])
        y0, y1 = (a[1], b[1]) if a[1] < b[1] else (b[1], a[1])
        z0, z1 = (a[2], b[2]) if a[2] < b[2] else (b[2], a[2])
        x0, x1, y0, y1 = x0 - reach, x1 + reach, y0 - reach, y1 + reach
        z0, z1 = z0 + (z_bottom_m - _BOUND_PAD_M), z1 + (z_bottom_m + height_m + _BOUND_PAD_M)
        if world.n_boxes <= _FEW_BOXES:
            near = [(c, h) for lo, hi, c, h in world._box_rows if lo[0] < x1 and hi[0] > x0 and lo[1] < y1 and hi[1] > y0 and lo[2] < z1 and hi[2] > z0]
        else:
            idx = np.flatnonzero((box_lo[:, 0] < x1) & (box_hi[:, 0] > x0) & (box_lo[:, 1] < y1) & (box_hi[:, 1] > y0) & (box_lo[:, 2] < z1) & (box_hi[:, 2] > z0))
            near = zip(world.box_center_m[idx].tolist(), world.box_half_m[idx].tolist())
        out[0] = any(_swept_one(a, b, c, h, half_length_m, half_width_m, z_bottom_m, height_m) for c, h in near)
        return out
    lo = np.minimum(a_m, b_m) + np.array([-reach, -reach, z_bottom_m - _BOUND_PAD_M])
    hi = np.maximum(a_m, b_m) + np.array([reach, reach, z_bottom_m + height_m + _BOUND_PAD_M])
    edge, box = overlapping_pairs(lo, hi, box_lo, box_hi)
    _mark_swept_hits(out, world, a_m, b_m, edge, box, half_length_m, half_width_m, z_bottom_m, height_m, chunk)
    return out


def swept_edges_collide(
    world: World,
    points_m: np.ndarray,
    ia: np.ndarray,
    ib: np.ndarray,
    half_length_m: float,
    half_width_m: float,
    z_bottom_m: float,
    height_m: float,
    chunk: int = 65536,
) -> np.ndarray:
    """``swept_boxes_collide(world, points_m[ia], points_m[ib], ...)`` for many edges among few points
    (a roadmap's candidates): the same answers.  An edge's bounds are the min and max of its two
    ends' (shifted by the body), and a binary search is monotone, so each end's place among the
    sorted box bounds is searched once per point and an edge's is the min or max of its two."""
    ia, ib = np.asarray(ia, np.int64), np.asarray(ib, np.int64)
    out = np.zeros(len(ia), dtype=bool)
    if world.n_boxes == 0 or len(ia) == 0:
        return out
    p = np.asarray(points_m, dtype=float).reshape(-1, 3)
    reach = float(np.hypot(half_length_m, half_width_m)) + _BOUND_PAD_M
    boxes = _SortedBoxes(world.box_lo_m, world.box_hi_m)
    # min(a, b) + c == min(a + c, b + c): rounding to the nearest double is monotone
    below_upper = boxes.below_upper(p + np.array([reach, reach, z_bottom_m + height_m + _BOUND_PAD_M]))
    above_lower = boxes.above_lower(p + np.array([-reach, -reach, z_bottom_m - _BOUND_PAD_M]))
    edge, box = boxes.pairs(len(ia), lambda s: (np.maximum(below_upper[ia[s]], below_upper[ib[s]]), np.minimum(above_lower[ia[s]], above_lower[ib[s]])))
    _mark_swept_hits(out, world, p[ia], p[ib], edge, box, half_length_m, half_width_m, z_bottom_m, height_m, chunk)
    return out


def _mark_swept_hits(out, world: World, a_m, b_m, edge, box, half_length_m, half_width_m, z_bottom_m, height_m, chunk: int) -> None:
    """Sets ``out[e]`` for each broad-phase pair (edge e, box k) the exact sweep test calls a hit,
    ``chunk`` pairs at a time (bounds the pair arrays in memory)."""
    for start in range(0, len(edge), chunk):
        e, k = edge[start : start + chunk], box[start : start + chunk]
        hit = _swept_pairs(a_m[e], b_m[e], world.box_center_m[k], world.box_half_m[k], half_length_m, half_width_m, z_bottom_m, height_m)
        out[e[hit]] = True


# Bounds are padded by this much so that rounding never drops a pair the exact test would call a hit.
_BOUND_PAD_M = 1e-6
# Up to this many boxes a single edge's broad phase is a loop over them in plain floats (numpy's
# per-call overhead is more than a few dozen comparisons).
_FEW_BOXES = 64
# Items are paired with boxes this many at a time (bounds the (items x box words) masks in memory).
_ITEMS_PER_CHUNK = 65536


def overlapping_pairs(lo: np.ndarray, hi: np.ndarray, box_lo: np.ndarray, box_hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(item, box) index pairs whose axis-aligned bounds overlap with positive volume, each pair once,
    ordered by item, then box.

    Per axis the boxes an item overlaps are those whose lower bound lies below the item's upper
    bound (a prefix of the boxes sorted by lower bound) and whose upper bound lies above the
    item's lower bound (a suffix of the boxes sorted by upper bound).  With a bit per box, each
    prefix and suffix is one precomputed mask, so an item's boxes are the AND of six masks it
    picks with a binary search: exact, with no grid to tune, and a few word operations per item
    and 64 boxes.
    """
    lo, hi = np.asarray(lo, float).reshape(-1, 3), np.asarray(hi, float).reshape(-1, 3)
    box_lo, box_hi = np.asarray(box_lo, float).reshape(-1, 3), np.asarray(box_hi, float).reshape(-1, 3)
    if len(lo) == 0 or len(box_lo) == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    boxes = _SortedBoxes(box_lo, box_hi)
    return boxes.pairs(len(lo), lambda s: (boxes.below_upper(hi[s]), boxes.above_lower(lo[s])))


class _SortedBoxes:
    """``overlapping_pairs``' boxes: per axis sorted by lower and by upper bound, with the masks of
    every prefix and suffix of those orders."""

    def __init__(self, box_lo: np.ndarray, box_hi: np.ndarray):
        k = len(box_lo)
        words = (k + 63) // 64
        one_hot = np.zeros((k, words), np.uint64)
        one_hot[np.arange(k), np.arange(k) // 64] = np.left_shift(np.uint64(1), (np.arange(k) % 64).astype(np.uint64))
        zero = np.zeros((1, words), np.uint64)
        self.below, self.above, self.lo_sorted, self.hi_sorted = [], [], [], []
        for axis in range(3):
            by_lo = np.argsort(box_lo[:, axis], kind="stable")
            by_hi = np.argsort(box_hi[:, axis], kind="stable")
            self.lo_sorted.append(box_lo[by_lo, axis])
            self.hi_sorted.append(box_hi[by_hi, axis])
            # below[c]: the c boxes of smallest lower bound; above[c]: all but the c of smallest upper bound
            self.below.append(np.concatenate([zero, np.bitwise_or.accumulate(one_hot[by_lo], axis=0)]))
            self.above.append(np.concatenate([np.bitwise_or.accumulate(one_hot[by_hi][::-1], axis=0)[::-1], zero]))

    def below_upper(self, hi: np.ndarray) -> np.ndarray:
        """(n, 3): per axis, how many boxes have a lower bound below each upper bound ``hi``."""
        return np.column_stack([np.searchsorted(self.lo_sorted[axis], hi[:, axis], side="left") for axis in range(3)])

    def above_lower(self, lo: np.ndarray) -> np.ndarray:
        """(n, 3): per axis, how many boxes have an upper bound at or below each lower bound ``lo``."""
        return np.column_stack([np.searchsorted(self.hi_sorted[axis], lo[:, axis], side="right") for axis in range(3)])

    def pairs(self, m: int, places) -> tuple[np.ndarray, np.ndarray]:
        """The (item, box) pairs of ``m`` items whose places among the sorted bounds ``places(slice)``
        gives, a chunk of items at a time (below_upper and above_lower of their bounds)."""
        items, boxes = [np.zeros(0, np.int64)], [np.zeros(0, np.int64)]
        for start in range(0, m, _ITEMS_PER_CHUNK):
            upper, lower = places(slice(start, start + _ITEMS_PER_CHUNK))
            mask = None
            for axis in range(3):
                # boxes with lower bound < the item's upper bound, and upper bound > the item's lower bound
                part = self.below[axis][upper[:, axis]]
                part &= self.above[axis][lower[:, axis]]
                mask = part if mask is None else mask & part
            row, word = np.nonzero(mask)
            bits = np.unpackbits(mask[row, word].astype("<u8").view(np.uint8).reshape(-1, 8), axis=1, bitorder="little")
            hit, bit = np.nonzero(bits)
            items.append(start + row[hit])
            boxes.append(64 * word[hit] + bit)
        return np.concatenate(items).astype(np.int64), np.concatenate(boxes).astype(np.int64)


def _swept_one(a, b, o, oh, half_l, half_w, z_bottom, height) -> bool:
    """``_swept_pairs`` for one edge and one box in plain floats, operation for operation the same."""
    dx, dy, dz = b[0] - a[0], b[1] - a[1], b[2] - a[2]
    norm = math.hypot(dx, dy)
    if norm > 1e-9:
        ux, uy = dx / max(norm, 1e-300), dy / max(norm, 1e-300)
    else:
        ux, uy = 1.0, 0.0
    wx, wy = -uy, ux
    t_enter, t_exit = 0.0, 1.0
    for nx, ny in ((1.0, 0.0), (-1.0, -0.0), (0.0, 1.0), (-0.0, -1.0), (ux, uy), (-ux, -uy), (wx, wy), (-wx, -wy)):
        h = (nx * o[0] + ny * o[1]) + (abs(nx) * oh[0] + abs(ny) * oh[1]) + (abs(nx * ux + ny * uy) * half_l + abs(nx * wx + ny * wy) * half_w)
        slack = h - (nx * a[0] + ny * a[1])
        n_d = nx * dx + ny * dy
        if abs(n_d) < 1e-12:
            if slack <= 0:
                return False
        elif n_d < 0:
            t_enter = max(t_enter, slack / n_d)
        else:
            t_exit = min(t_exit, slack / n_d)
    z_hi = o[2] + oh[2] - z_bottom
    z_lo = o[2] - oh[2] - z_bottom - height
    for c, n_a, n_d in ((z_hi, a[2], dz), (-z_lo, -a[2], -dz)):
        slack = c - n_a
        if abs(n_d) < 1e-12:
            if slack <= 0:
                return False
        elif n_d < 0:
            t_enter = max(t_enter, slack / n_d)
        else:
            t_exit = min(t_exit, slack / n_d)
    return t_enter < t_exit


def _swept_pairs(a, b, oc3, oh3, half_l, half_w, z_bottom, height):
    """The exact sweep test of edge a → b against box (oc3, oh3), row by row: (p,) bool."""
    d = b - a
    dxy = d[:, :2]
    norm = np.hypot(dxy[:, 0], dxy[:, 1])
    u = np.where(norm[:, None] > 1e-9, dxy / np.maximum(norm, 1e-300)[:, None], np.array([1.0, 0.0]))
    w = np.stack([-u[:, 1], u[:, 0]], axis=1)
    ex = np.broadcast_to(np.array([1.0, 0.0]), u.shape)
    ey = np.broadcast_to(np.array([0.0, 1.0]), u.shape)
    normals = np.stack([ex, -ex, ey, -ey, u, -u, w, -w], axis=1)  # (p, 8, 2)
    oc, oh = oc3[:, :2], oh3[:, :2]
    # support of the obstacle rectangle plus the rotated robot rectangle
    n_dot_o = np.einsum("mpj,mj->mp", normals, oc)
    rect = np.abs(normals[..., 0]) * oh[:, 0, None] + np.abs(normals[..., 1]) * oh[:, 1, None]
    robot = np.abs(np.einsum("mpj,mj->mp", normals, u)) * half_l + np.abs(np.einsum("mpj,mj->mp", normals, w)) * half_w
    h = n_dot_o + rect + robot  # (p, 8)
    n_dot_a = np.einsum("mpj,mj->mp", normals, a[:, :2])
    n_dot_d = np.einsum("mpj,mj->mp", normals, dxy)
    z_lo = oc3[:, 2] - oh3[:, 2] - z_bottom - height
    z_hi = oc3[:, 2] + oh3[:, 2] - z_bottom
    # half-spaces n·p < c: the eight xy ones, then z < z_hi and -z < -z_lo
    nA = np.concatenate([n_dot_a, a[:, 2:3], -a[:, 2:3]], axis=1)
    nD = np.concatenate([n_dot_d, d[:, 2:3], -d[:, 2:3]], axis=1)
    c = np.concatenate([h, z_hi[:, None], -z_lo[:, None]], axis=1)
    slack = c - nA  # > 0 where the start point satisfies the half-space
    parallel = np.abs(nD) < 1e-12
    with np.errstate(divide="ignore", invalid="ignore"):
        t = slack / nD
    t_enter = np.max(np.where(~parallel & (nD < 0), t, 0.0), axis=1)
    t_exit = np.min(np.where(~parallel & (nD > 0), t, 1.0), axis=1)
    blocked_parallel = np.any(parallel & (slack <= 0), axis=1)
    return (t_enter < t_exit) & ~blocked_parallel


@dataclass(frozen=True)
class FrictionRegion:
    """A flat rectangle with its friction: the ground, a patch of it, or a walkable box top."""

    name: str
    z_m: float
    xy_min: tuple[float, float]
    xy_max: tuple[float, float]
    static: float  # mu_s
    kinetic: float  # mu_c
    walkable: bool = True  # a trot holds its pyramid here (simulation.walk.friction_gait)
    speed_factor: float = 1.0  # walking here takes this times as long as at the planner's walk speed (inf: not walkable)


def friction_regions(config: WorldConfig, default_static: float, default_kinetic: float) -> tuple[FrictionRegion, ...]:
    """Ground, then its patches, then every walkable box top, with their friction.

    The friction under a point is that of the highest region containing it, the later one at equal
    height (a patch over the ground).  ``default_*``: the ground's when the world gives none (the
    model's ``ground.mu_s`` / ``mu_c``); a box top without its own has the ground's.
    """
    lo, hi = config.bounds.min, config.bounds.max
    g = config.ground.friction
    g_s, g_k = (g.static, g.kinetic) if g is not None else (float(default_static), float(default_kinetic))
    out = [FrictionRegion("ground", float(lo[2]), (float(lo[0]), float(lo[1])), (float(hi[0]), float(hi[1])), g_s, g_k)]
    for i, p in enumerate(config.patches):
        out.append(FrictionRegion(p.label(i), float(lo[2]), (float(p.min[0]), float(p.min[1])), (float(p.max[0]), float(p.max[1])), p.friction.static, p.friction.kinetic))
    for i, b in enumerate(config.boxes):
        if not b.walkable:
            continue
        c, h = np.asarray(b.center, float), np.asarray(b.size, float) / 2.0
        f_s, f_k = (b.friction.static, b.friction.kinetic) if b.friction is not None else (g_s, g_k)
        name = f"platform top of box {i}" + (f" ({b.name})" if b.name else "")
        out.append(FrictionRegion(name, float(c[2] + h[2]), (float(c[0] - h[0]), float(c[1] - h[1])), (float(c[0] + h[0]), float(c[1] + h[1])), f_s, f_k))
    return tuple(out)


def region_under(regions: tuple[FrictionRegion, ...], x_m: float, y_m: float, z_m: float, above_m: float = 0.05) -> FrictionRegion | None:
    """The region a point at (x, y, z) stands on: the highest containing (x, y) whose top is at most
    ``above_m`` above z (the later at equal height), as the ROM's ground model picks it."""
    best = None
    for r in regions:
        if r.xy_min[0] <= x_m <= r.xy_max[0] and r.xy_min[1] <= y_m <= r.xy_max[1] and r.z_m <= z_m + above_m:
            if best is None or r.z_m >= best.z_m:
                best = r
    return best


def walk_regions(experiment) -> tuple[FrictionRegion, ...]:
    """``friction_regions`` of an experiment's world with what walking there costs: a region is
    walkable if ``simulation.walk.friction_gait`` has a trot for its mu_c, and walking it takes
    ``costs.walk_speed_mps / min(costs.walk_speed_mps, that trot's speed)`` times as long."""
    ground, walk, v = experiment.model.ground, experiment.simulation.walk, float(experiment.costs.walk_speed_mps)
    out = []
    for r in friction_regions(experiment.world, ground.mu_s, ground.mu_c):
        row = walk.gait_at(r.kinetic)
        factor = v / min(v, row.speed_mps) if row is not None else math.inf
        out.append(FrictionRegion(r.name, r.z_m, r.xy_min, r.xy_max, r.static, r.kinetic, row is not None, factor))
    return tuple(out)
