"""Validity: which states and edges of the walk/fly space the world allows.

State rule (both modes): the turn-in-place cylinder of the mode's body
(radius r = ½·hypot(length, width), from clearance to clearance + height
above the base point) lies inside the world bounds and overlaps no box.  A
walk state must also stand on a walkable surface: z equals the ground's or a
platform top's height and xy lies at least r inside that rectangle.

Edge rule (a → b, straight line, |p_b − p_a| ≤ R):
- walk → walk: both on the same surface; the walking body box, heading along
  the edge, sweeps free (needs walk among the allowed modes);
- anything with a fly end: the robot transforms where it stands at a walk
  end (so the fly body must be valid there), and the flying body box, heading
  along the edge, sweeps free (needs fly among the allowed modes).

The sweep is exact: fcl against the convex hull of the two end boxes for a
single edge (``edge_rejection``) and a vectorised Minkowski-sum clip for a
batch (``batch_edge_validity``); tests hold the two to the same answers.
"""

from __future__ import annotations

from typing import Iterable, Optional

import fcl
import numpy as np
import ompl.base as ob
from scipy.spatial import ConvexHull

from mmplan.costs.energy import edge_walks
from mmplan.costs.surfaces import unwalkable_near
from mmplan.modes import Mode
from mmplan.world import World, overlapping_pairs, swept_boxes_collide, swept_edges_collide
from mmplan.statespaces.robot import BodyBox, RobotShape
from mmplan.statespaces.space import read_mode, read_position

_EPS = 1e-9
# A body whose bounds, widened by this, overlap no box's collides with none (fcl's broad phase would
# not even reach its narrow phase): ``states_valid`` asks fcl only about the others.
_CLEAR_PAD_M = 1e-3


def _cylinder_object(body: BodyBox, p_m) -> fcl.CollisionObject:
    centre = np.array([p_m[0], p_m[1], p_m[2] + body.clearance_m + body.height_m / 2.0])
    return fcl.CollisionObject(fcl.Cylinder(body.turn_radius_m, body.height_m), fcl.Transform(centre))


def _state_problem(world: World, shape: RobotShape, p: np.ndarray, mode: Mode) -> Optional[str]:
    """Which state rule fails first ("bounds_xy", "bounds_z", "surface", "slippery", "collision"), or None."""
    body = shape.body(mode)
    r = body.turn_radius_m
    lo, hi = world.bounds_min_m, world.bounds_max_m
    if not (lo[0] + r <= p[0] <= hi[0] - r and lo[1] + r <= p[1] <= hi[1] - r):
        return "bounds_xy"
    if p[2] < lo[2] - _EPS or p[2] + body.top_m > hi[2]:
        return "bounds_z"
    if mode is Mode.WALK and world.surface_under(p, margin_m=r) is None:
        return "surface"
    if mode is Mode.WALK and world.walk_regions and unwalkable_near(world.walk_regions, p, p, r) is not None:
        return "slippery"
    if world.collides(_cylinder_object(body, p)):
        return "collision"
    return None


def state_is_valid(world: World, shape: RobotShape, p_m, mode: Mode) -> bool:
    """The state rules of ``state_rejection``, without building a message (for hot loops)."""
    return _state_problem(world, shape, np.asarray(p_m, dtype=float), mode) is None


def states_valid(world: World, shape: RobotShape, points_m: np.ndarray, mode: Mode) -> np.ndarray:
    """(n,) bool: ``state_is_valid`` of each base point, in one pass.  The bound and surface rules are
    the same comparisons on arrays, and fcl decides only for the bodies whose bounds come within
    _CLEAR_PAD_M of a box's (the rest overlap no box's bounds, so fcl finds no collision)."""
    p = np.asarray(points_m, dtype=float).reshape(-1, 3)
    body = shape.body(mode)
    r = body.turn_radius_m
    lo, hi = world.bounds_min_m, world.bounds_max_m
    x, y, z = p[:, 0], p[:, 1], p[:, 2]
    ok = (lo[0] + r <= x) & (x <= hi[0] - r) & (lo[1] + r <= y) & (y <= hi[1] - r)
    ok &= ~((z < lo[2] - _EPS) | (z + body.top_m > hi[2]))
    if mode is Mode.WALK:  # world.surface_under(p, margin_m=r) is not None
        on = np.zeros(len(p), dtype=bool)
        for surface in world.surfaces:
            on |= (np.abs(z - surface.z_m) <= 1e-6) & (surface.xy_min[0] + r <= x) & (x <= surface.xy_max[0] - r) & (surface.xy_min[1] + r <= y) & (y <= surface.xy_max[1] - r)
        ok &= on
        if world.walk_regions:
            idx = np.flatnonzero(ok)
            ok[idx] = [unwalkable_near(world.walk_regions, q, q, r) is None for q in p[idx]]
    idx = np.flatnonzero(ok)
    if idx.size and world.n_boxes:
        q = p[idx]
        reach = r + _CLEAR_PAD_M
        body_lo = q + np.array([-reach, -reach, body.clearance_m - _CLEAR_PAD_M])
        body_hi = q + np.array([reach, reach, body.top_m + _CLEAR_PAD_M])
        near, _ = overlapping_pairs(body_lo, body_hi, world.box_lo_m, world.box_hi_m)
        for i in idx[np.unique(near)]:
            ok[i] = not world.collides(_cylinder_object(body, p[i]))
    return ok


def state_rejection(world: World, shape: RobotShape, p_m, mode: Mode) -> Optional[str]:
    """Why the state (base point ``p_m``, ``mode``) is invalid, or None if it is valid."""
    p = np.asarray(p_m, dtype=float)
    problem = _state_problem(world, shape, p, mode)
    if problem is None:
        return None
    body = shape.body(mode)
    r = body.turn_radius_m
    if problem == "bounds_xy":
        return f"outside the world bounds (the {mode.value} body needs {r:.2f} m from the x/y walls)"
    if problem == "bounds_z":
        return f"outside the world bounds in z (the {mode.value} body spans z + [{body.clearance_m:.2f}, {body.top_m:.2f}] m)"
    if problem == "surface":
        heights = sorted({s.z_m for s in world.surfaces})
        return (
            "not on a walkable surface (walk states stand on the ground or a platform top, "
            f"at least {r:.2f} m inside its edges; surface heights: {', '.join(f'{h:g}' for h in heights)} m)"
        )
    if problem == "slippery":
        return f"within {r:.2f} m of {unwalkable_near(world.walk_regions, p, p, r)}, too slippery for any trot (simulation.walk.friction_gait)"
    hits = world.boxes_overlapping_cylinder(p, r, p[2] + body.clearance_m, p[2] + body.top_m)
    where = ", ".join(dict.fromkeys(world.box_label(i) for i in hits)) or "a box"
    return f"in collision: the {mode.value} body overlaps {where}"


def _heading_axes(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    d = b[:2] - a[:2]
    n = float(np.hypot(d[0], d[1]))
    u = d / n if n > 1e-9 else np.array([1.0, 0.0])
    return u, np.array([-u[1], u[0]])


def _swept_hull_object(body: BodyBox, a: np.ndarray, b: np.ndarray) -> fcl.CollisionObject:
    u, w = _heading_axes(a, b)
    corners = []
    for p in (a, b):
        for sl in (-0.5, 0.5):
            for sw in (-0.5, 0.5):
                xy = p[:2] + sl * body.length_m * u + sw * body.width_m * w
                for z in (body.clearance_m, body.top_m):
                    corners.append((xy[0], xy[1], p[2] + z))
    pts = np.array(corners)
    hull = ConvexHull(pts)
    faces = np.hstack([np.full((len(hull.simplices), 1), 3), hull.simplices]).ravel()
    return fcl.CollisionObject(fcl.Convex(pts, len(hull.simplices), faces), fcl.Transform())


def edge_mode(mode_a: Mode, mode_b: Mode) -> Mode:
    """The locomotion an edge uses: walk only between two walk states."""
    return Mode.WALK if edge_walks(mode_a.index, mode_b.index) else Mode.FLY


def edge_rejection(
    world: World,
    shape: RobotShape,
    radius_m: float,
    allowed_modes: Iterable[Mode],
    p_a, mode_a: Mode, p_b, mode_b: Mode,
    sweep_with_fcl: bool = True,
    ends_known_valid: bool = False,
) -> Optional[str]:
    """Why the straight edge a → b is invalid (None if valid).

    The sweep is checked by fcl on the exact swept hull, or with
    ``sweep_with_fcl=False`` by the equivalent vectorised test (faster for
    one edge at a time too: no hull to build).  ``ends_known_valid`` skips
    re-checking the end states (a caller that has just checked them)."""
    a = np.asarray(p_a, dtype=float)
    b = np.asarray(p_b, dtype=float)
    if float(np.linalg.norm(b - a)) > radius_m:
        return f"longer than R = {radius_m} m"
    kind = edge_mode(mode_a, mode_b)
    if kind not in tuple(allowed_modes):
        return f"needs {kind.value}, which is not among the allowed modes"
    for p, m in ((a, mode_a), (b, mode_b)) if not ends_known_valid else ():
        reason = state_rejection(world, shape, p, m)
        if reason:
            return f"end state {reason}"
    if kind is Mode.WALK:
        r = shape.walk.turn_radius_m
        sa, sb = world.surface_under(a, r), world.surface_under(b, r)
        if sa is None or sb is None or sa.surface_id != sb.surface_id:
            return "walk edge between different surfaces"
        if world.walk_regions and unwalkable_near(world.walk_regions, a, b, r) is not None:
            return f"walk edge passes within {r:.2f} m of {unwalkable_near(world.walk_regions, a, b, r)}, too slippery to walk"
    else:
        for p, m in ((a, mode_a), (b, mode_b)):
            if m is Mode.WALK and not state_is_valid(world, shape, p, Mode.FLY):
                return "no room to transform at the walk end"
    if not np.any(a != b):
        return None
    body = shape.body(kind)
    if sweep_with_fcl:
        hit = world.collides(_swept_hull_object(body, a, b))
    else:
        hit = bool(swept_boxes_collide(world, a, b, body.length_m / 2, body.width_m / 2, body.clearance_m, body.height_m)[0])
    if hit:
        return "swept body hits a box"
    return None


def transform_clearance(world: World, shape: RobotShape, p_m: np.ndarray) -> np.ndarray:
    """(n,) bool: the fly body is valid at each base point (room to transform in place)."""
    return states_valid(world, shape, p_m, Mode.FLY)


def batch_edge_validity(
    world: World,
    shape: RobotShape,
    radius_m: float,
    allowed_modes: Iterable[Mode],
    positions_m: np.ndarray,
    modes: np.ndarray,
    surface_ids: np.ndarray,
    can_transform: np.ndarray,
    pairs: np.ndarray,
) -> np.ndarray:
    """(m,) bool validity of edges between *valid* nodes, by the same rules as ``edge_rejection``.

    ``modes`` holds Mode.index per node, ``surface_ids`` the surface a walk
    node stands on (-1 for fly nodes), ``can_transform`` whether the fly body
    fits at a node; ``pairs`` is (m, 2) node indices.
    """
    allowed = tuple(allowed_modes)
    pairs = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
    ia, ib = pairs[:, 0], pairs[:, 1]
    a, b = positions_m[ia], positions_m[ib]
    within = np.linalg.norm(b - a, axis=1) <= radius_m
    walk_a = modes[ia] == Mode.WALK.index
    walk_b = modes[ib] == Mode.WALK.index
    is_walk_edge = edge_walks(modes[ia], modes[ib])
    ok = within.copy()
    ok &= np.where(is_walk_edge, Mode.WALK in allowed, Mode.FLY in allowed)
    ok &= ~is_walk_edge | (surface_ids[ia] == surface_ids[ib])
    ok &= is_walk_edge | ((~walk_a | can_transform[ia]) & (~walk_b | can_transform[ib]))
    if world.walk_regions and not all(reg.walkable for reg in world.walk_regions):
        r = shape.walk.turn_radius_m
        idx = np.flatnonzero(ok & is_walk_edge)
        ok[idx] &= np.array([unwalkable_near(world.walk_regions, a[i], b[i], r) is None for i in idx], dtype=bool)  # feet off the ice
    for kind, select in ((Mode.WALK, is_walk_edge), (Mode.FLY, ~is_walk_edge)):
        idx = np.flatnonzero(ok & select)
        if idx.size == 0:
            continue
        body = shape.body(kind)
        hit = swept_edges_collide(world, positions_m, ia[idx], ib[idx], body.length_m / 2, body.width_m / 2, body.clearance_m, body.height_m)
        ok[idx[hit]] = False
    return ok


class WorldValidityChecker(ob.StateValidityChecker):
    """OMPL StateValidityChecker: ``state_rejection`` is None."""

    def __init__(self, si: ob.SpaceInformation, world: World, shape: RobotShape):
        super().__init__(si)
        self._world = world
        self._shape = shape

    def isValid(self, state) -> bool:
        return state_is_valid(self._world, self._shape, read_position(state), read_mode(state))


class MultiModalMotionValidator(ob.MotionValidator):
    """OMPL MotionValidator for walk, fly and transition edges.

    Edges between states the table decides (roadmap nodes, query states and
    improvement samples, screened in one vectorised pass) are answered from
    ``table``; any other edge goes through fcl via ``edge_rejection``.
    """

    def __init__(self, si, world: World, shape: RobotShape, radius_m: float, allowed_modes, table: "EdgeTable"):
        super().__init__(si)
        self._world = world
        self._shape = shape
        self._radius_m = radius_m
        self._allowed = tuple(allowed_modes)
        self._table = table
        self._lookup = table.lookup  # bound once: PRM calls checkMotion for every candidate edge
        self._lookups_before = table.lookups
        self.direct_checks = 0

    @property
    def table_checks(self) -> int:
        """checkMotion calls the table answered."""
        return self._table.lookups - self._lookups_before

    def checkMotion(self, s1, s2) -> bool:
        known = self._lookup(s1, s2)
        if known is not None:
            return known
        self.direct_checks += 1
        return edge_rejection(self._world, self._shape, self._radius_m, self._allowed, read_position(s1), read_mode(s1), read_position(s2), read_mode(s2)) is None


_PAIR_SHIFT = 32  # a pair (i, j), i < j, of state ids is the one int i << 32 | j (dict keys: ints hash fastest)


class EdgeTable:
    """Validity and weight of the screened candidate edges among the states PRM's graph holds.

    Each state added gets an id (roadmap nodes, query states, improvement samples, in order).
    OMPL hands the callbacks the state objects PRM stores, the same Python object for the same
    state as long as one is kept, so while ``bind`` is on (PRM adding milestones) a state is
    remembered by identity and its position and mode are read only the first time; otherwise it
    is found by (position, mode): a state at another state's position in another mode is another
    state.  Two states at one position in one mode share an id (the same edges), unless the first
    is hidden (an earlier query's): then the newcomer takes the key over.

    With ``decides`` (the vectorised screen ran) every pair of known states the table holds no
    edge for is invalid (never screened: longer than R, or involving a hidden state); without it
    ``lookup`` returns None and fcl decides.
    """

    def __init__(self, decides: bool = True):
        self.decides = decides
        self.bind = False
        self.positions_m = np.zeros((0, 3))
        self.modes = np.zeros(0, np.int64)
        self.hidden = np.zeros(0, bool)
        self._hidden: set[int] = set()
        self._by_key: dict[tuple, int] = {}
        self._by_object: dict = {}  # OMPL state object -> id (keeps the object, so it stays the one OMPL hands out)
        self._canon = np.zeros(0, np.int64)  # per id: the id its edges are stored under
        self._valid: dict[int, float] = {}
        self.lookups = 0  # edges ``lookup`` answered (counted here: an attribute of the OMPL validator costs more per call)
        # the last valid edge ``lookup`` answered for bound states: PRM asks its weight right after
        self._last: tuple = (None, None, 0.0)

    def __len__(self) -> int:
        return len(self.modes)

    def add_states(self, positions_m: np.ndarray, modes: np.ndarray) -> None:
        """Add states (ids len(self), len(self) + 1, ...)."""
        positions_m = np.asarray(positions_m, float).reshape(-1, 3)
        modes = np.asarray(modes, np.int64).reshape(-1)
        n0 = len(self)
        canon = np.arange(n0, n0 + len(modes))
        for k, (p, m) in enumerate(zip(positions_m.tolist(), modes.tolist())):
            key = (p[0], p[1], p[2], m)
            first = self._by_key.get(key)
            if first is None or first in self._hidden:
                self._by_key[key] = n0 + k
            else:
                canon[k] = first
        self.positions_m = np.concatenate([self.positions_m, positions_m])
        self.modes = np.concatenate([self.modes, modes])
        self.hidden = np.concatenate([self.hidden, np.zeros(len(modes), bool)])
        self._canon = np.concatenate([self._canon, canon])

    def add_edges(self, pairs: np.ndarray, weights_J: np.ndarray) -> None:
        """Valid edges (ids) and their symmetric weights."""
        pairs = self._canon[np.asarray(pairs, np.int64).reshape(-1, 2)]
        lo, hi = np.minimum(pairs[:, 0], pairs[:, 1]), np.maximum(pairs[:, 0], pairs[:, 1])
        self._valid.update(zip(((lo << _PAIR_SHIFT) | hi).tolist(), np.asarray(weights_J, float).tolist()))

    def hide(self, ids: np.ndarray) -> None:
        """Hide states (a finished query's): ``hidden`` marks them, and no new state shares their id.

        ``is_hidden`` answers for the ids ``state_id`` returns: a state sharing a visible state's
        id (same position and mode) is that state, as far as edges go."""
        ids = np.asarray(ids, np.int64)
        self.hidden[ids] = True
        self._hidden.update(ids[self._canon[ids] == ids].tolist())

    def is_hidden(self, i: int) -> bool:
        return i in self._hidden

    def state_id(self, state) -> Optional[int]:
        """The id of an OMPL state (the first one's, for states at one position in one mode), or
        None for a state the table does not hold."""
        i = self._by_object.get(state)
        if i is not None:
            return i
        p = read_position(state)
        i = self._by_key.get((p[0], p[1], p[2], state[1].value))
        if i is not None and self.bind:
            self._by_object[state] = i
        return i

    # lookup and weight run once per candidate edge while PRM builds: kept to a few dict reads
    def lookup(self, s1, s2) -> Optional[bool]:
        """Whether the edge between two OMPL states is valid; None when the table cannot say."""
        if not self.decides:
            return None
        ids = self._by_object
        i = ids.get(s1)
        j = ids.get(s2)
        if i is None or j is None:
            i, j = self.state_id(s1), self.state_id(s2)
            if i is None or j is None:
                return None
        self.lookups += 1
        w = self._valid.get((i << _PAIR_SHIFT) | j if i < j else (j << _PAIR_SHIFT) | i)
        if w is None:
            return False
        if self.bind:
            self._last = (s1, s2, w)
        return True

    def weight(self, s1, s2) -> Optional[float]:
        """The symmetric weight of a valid edge the table holds, else None."""
        last = self._last
        if last[0] is s1 and last[1] is s2:
            return last[2]
        i, j = self.state_id(s1), self.state_id(s2)
        if i is None or j is None:
            return None
        return self._valid.get((i << _PAIR_SHIFT) | j if i < j else (j << _PAIR_SHIFT) | i)

    @property
    def n_valid(self) -> int:
        return len(self._valid)

    def forget_objects(self) -> None:
        """Drop the remembered OMPL state objects (before PRM frees its states)."""
        self._by_object.clear()
        self._last = (None, None, 0.0)
