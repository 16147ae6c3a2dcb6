"""The energy model as pure functions: what the planner optimises and reports.

Two levels, both from one ``CostConfig``:

**Edges** (what A* optimises exactly).  Directed edge energy a → b, d = |p_b − p_a|, Δz = z_b − z_a:

- walk edge:   c_w · d                                  (c_w = walk_power_W / walk_speed_mps)
- fly edge:    c_f · d + c_z · max(Δz, 0)               (c_f = hover_power_W / flight_speed_mps; c_z the climb cost,
                                                          m g by default; descent recovers nothing)
- walk → fly:  plus T = C_t + takeoff_J + P_f Δt_to      (C_t = transition_power_W · transition_time_s)
- fly → walk:  plus L = C_t + landing_J + P_f Δt_land

Δt_to and Δt_land are the flight controller's take-off and landing overheads over cruising at v_f
(vertical take-off, speed ramps, approach; ``flight_profile``, zero without it), taken on a long
straight flight.  OMPL's PRM stores one weight per undirected edge, so the roadmap holds the
symmetric part  w = c_w·d walking, c_f·d + ½·c_z·|Δz| flying, plus (T + L)/2 on a mode change.  Height changes only
happen in flight, so along any path Σ max(Δz, 0) = (Σ|Δz| + z_goal − z_start)/2, and a path
takes off once more than it lands when it ends in the air and starts on the ground (and vice
versa): the directed total is Σ w + ½ c_z (z_goal − z_start) + ½ (T − L)([goal flies] − [start flies]),
a constant per query, which leaves A*'s choice of path unchanged.

**Paths** (what the planner reports and refinement minimises, ``path_energy``).  The path is cut
into segments like the simulation's (consecutive fly edges form one flight).  A walk segment costs
c_w · length + ``walk_run_J`` (start and stop, if it moves) + ``turn_J_per_rad`` · |θ| for each heading change
θ beyond ``turn_in_place_rad`` (at its interior waypoints, and at its first one after a landing,
against the heading the flight landed with: the controller's heading reference, rate-limited).  A flight costs P_f times the duration of the
controller's reference along its polyline (``flight_time_s``; d / v_f without ``flight_profile``)
plus the climb and the fixed terms of its mode changes.  Without the calibrated terms (the
defaults) both levels are the paper's model and agree edge by edge.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from functools import reduce
from operator import add
from typing import NamedTuple, Optional

import numpy as np

from mmplan.config import CostConfig, FlightProfileConfig
from mmplan.costs.surfaces import cheapest_walk_factor, walk_factor, walk_factors
from mmplan.modes import Mode

WALK = Mode.WALK.index
FLY_HEADING_MIN_FRAC = 0.3  # the flight controller yaws toward an edge only when this much of it is horizontal (sim.control_fly.HEADING_MIN_FRAC)
FLIGHTS_KEPT = 3  # flights of one shape a pricer remembers: a window of refinement holds a few
MOVED_MAX = 2  # waypoints a trial move of refinement changes (a joint move: a take-off or landing point and its fly neighbour)
LONG_FLIGHT_M = 100.0  # m, the straight flight on which the take-off and landing overheads are taken


def edge_walks(mode_a, mode_b):
    """The one rule for an edge's locomotion: it walks only if both ends walk (else it flies).

    Mode indices, scalars or numpy arrays (then elementwise)."""
    if isinstance(mode_a, np.ndarray) or isinstance(mode_b, np.ndarray):
        return (np.asarray(mode_a) == WALK) & (np.asarray(mode_b) == WALK)
    return mode_a == WALK and mode_b == WALK


# ---------------------------------------------------------------- flight profile
def _segment_time_s(length_m: float, u0: float, u1: float, v_max: float, accel: float) -> float:
    """Trapezoidal time over one polyline edge from speed u0 to u1 (both reachable), at most v_max."""
    if length_m <= 0.0:
        return 0.0
    # min(a, b) written as `b if b < a else a`, max(a, b) as `b if b > a else a` (what the builtins
    # return, ties included) in the profile's hot loops: the same floats without the calls
    square = accel * length_m + 0.5 * (u0 * u0 + u1 * u1)
    peak = math.sqrt(square if square > 0.0 else 0.0)
    v_peak = peak if peak < v_max else v_max
    ramps_m = (2.0 * v_peak * v_peak - u0 * u0 - u1 * u1) / (2.0 * accel)
    cruise_m = length_m - ramps_m
    cruise_m = cruise_m if cruise_m > 0.0 else 0.0
    return (v_peak - u0) / accel + (v_peak - u1) / accel + cruise_m / v_peak


def profile_edges(points_m, speed_mps: float, accel_mps2: float, corner_min_frac: float, lateral_accel_mps2: Optional[float] = None) -> tuple[list, list]:
    """Duration of the flight controller's reference along a polyline: rest to rest, at most
    ``speed_mps``, ramps at ``accel_mps2``, each interior vertex passed at no more than its corner
    speed (``corner_speed_mps``; the time-optimal trapezoidal profile).

    Returns (the polyline's edges as direction vectors, the seconds spent on each)."""
    raw = points_m.tolist() if isinstance(points_m, np.ndarray) else [list(map(float, q)) for q in points_m]
    return _profile_edges(raw, speed_mps, accel_mps2, corner_min_frac, lateral_accel_mps2)


def _profile_edges(raw: list, speed_mps: float, accel_mps2: float, corner_min_frac: float, lateral_accel_mps2: Optional[float]) -> tuple[list, list]:
    """``profile_edges`` of a polyline given as lists of floats."""
    profile = _Profile.of(_distinct(raw), speed_mps, accel_mps2, corner_min_frac, lateral_accel_mps2)
    return ([], []) if profile is None else (profile.seg, profile.times)


def _dist(a, b) -> float:
    """|b − a| as √(x² + y² + z²) in that order.  Not math.dist, whose compensated sum rounds
    differently from one Python version to the next: every length the path price uses is this one,
    so the compiled pricer (``costs/path_price.c``) gives the same floats."""
    x, y, z = b[0] - a[0], b[1] - a[1], b[2] - a[2]
    return math.sqrt(x * x + y * y + z * z)


def _distinct(raw: list) -> list:
    """The polyline without the points within 1e-6 m of the one kept before them."""
    pts = [raw[0]] if raw else []
    for q in raw[1:]:
        if _dist(pts[-1], q) > 1e-6:
            pts.append(q)
    return pts


def _edge(a: list, b: list) -> tuple[tuple, float]:
    x, y, z = b[0] - a[0], b[1] - a[1], b[2] - a[2]
    return (x, y, z), math.sqrt(x * x + y * y + z * z)


def corner_speed_mps(a, b, speed_mps: float, corner_min_frac: float, lateral_accel_mps2: Optional[float]) -> float:
    """The speed at which the flight controller's reference passes a vertex between the edges (direction
    vectors, their lengths the edges' lengths) ``a`` and ``b`` (sim.control_fly.PolylineReference
    uses this function):

        v_c = min(v · max(c_min, 1 − θ/π),  √(a_lat · r)),     r = d / tan(θ/2),  d = min(|a|, |b|) / 2

    θ the turning angle.  The first term is the slow-down of a sharp corner.  The second bounds the
    centripetal acceleration v²/r by ``lateral_accel_mps2``: r is the radius of the largest circular
    fillet tangent to both edges that leaves each edge's other half to the next corner (its tangent
    points are d from the vertex), so a corner rounded by many short edges is as slow as the circle
    it approximates, a corner between long edges is bounded by a wide fillet, a straight vertex
    (θ = 0) not at all and a reversal (θ = π) stops.  None: no lateral bound (the rule before it had one)."""
    length_a = math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])
    length_b = math.sqrt(b[0] * b[0] + b[1] * b[1] + b[2] * b[2])
    return _corner_mps(a, b, length_a, length_b, speed_mps, corner_min_frac, lateral_accel_mps2)


def _corner_mps(a: tuple, b: tuple, length_a: float, length_b: float, speed_mps: float, corner_min_frac: float, lateral_accel_mps2: Optional[float]) -> float:
    """``corner_speed_mps`` with the edges' lengths given."""
    cos = (a[0] * b[0] + a[1] * b[1] + a[2] * b[2]) / (length_a * length_b)
    cos = cos if cos > -1.0 else -1.0
    cos = cos if cos < 1.0 else 1.0
    frac = 1.0 - math.acos(cos) / math.pi
    v = speed_mps * (frac if frac > corner_min_frac else corner_min_frac)
    if lateral_accel_mps2 is None or cos == 1.0:
        return v
    # r = d / tan(θ/2) = d·√((1 + cos θ) / (1 − cos θ)): 0 at a reversal, without trigonometry
    half_m = 0.5 * (length_a if length_a < length_b else length_b)
    v_lat = math.sqrt(lateral_accel_mps2 * half_m * math.sqrt((1.0 + cos) / (1.0 - cos)))
    return v_lat if v_lat < v else v


class _Profile:
    """The trapezoidal profile of a polyline of distinct points, kept edge by edge and pass by pass,
    so that a polyline differing in a few points is profiled from it (``moved``) with the same
    operations on the same values as from scratch: the same floats."""

    __slots__ = ("poly", "seg", "lengths", "caps", "fwd", "u", "times")

    def __init__(self, poly, seg, lengths, caps, fwd, u, times):
        self.poly, self.seg, self.lengths, self.caps, self.fwd, self.u, self.times = poly, seg, lengths, caps, fwd, u, times

    @staticmethod
    def of(pts: list, speed_mps: float, accel_mps2: float, corner_min_frac: float, lateral_accel_mps2: Optional[float]) -> Optional["_Profile"]:
        """The profile of ``pts`` (no two consecutive within 1e-6 m); None for fewer than two points."""
        n = len(pts)
        if n < 2:
            return None
        seg, lengths = [], []
        for k in range(n - 1):
            d, length = _edge(pts[k], pts[k + 1])
            seg.append(d)
            lengths.append(length)
        caps = [speed_mps] * n
        caps[0] = caps[-1] = 0.0
        for k in range(1, n - 1):
            caps[k] = _corner_mps(seg[k - 1], seg[k], lengths[k - 1], lengths[k], speed_mps, corner_min_frac, lateral_accel_mps2)
        fwd = caps[:]
        for k in range(1, n):  # forward: what acceleration can reach
            v = math.sqrt(fwd[k - 1] * fwd[k - 1] + 2.0 * accel_mps2 * lengths[k - 1])
            if v < fwd[k]:
                fwd[k] = v
        u = fwd[:]
        for k in range(n - 2, -1, -1):  # backward: what deceleration allows
            v = math.sqrt(u[k + 1] * u[k + 1] + 2.0 * accel_mps2 * lengths[k])
            if v < u[k]:
                u[k] = v
        times = [_segment_time_s(lengths[k], u[k], u[k + 1], speed_mps, accel_mps2) for k in range(n - 1)]
        return _Profile(pts, seg, lengths, caps, fwd, u, times)

    def moved(self, poly: list, changed: list, speed_mps: float, accel_mps2: float, corner_min_frac: float, lateral_accel_mps2: Optional[float]) -> Optional[tuple["_Profile", list]]:
        """(The profile of ``poly``, the edges whose direction or time differ) for a polyline of as many
        points as this one's that differs from it in the points ``changed`` (ascending); None when a
        changed edge is within 1e-6 m (``_distinct`` would drop a point: profile it from scratch).
        Only the changed edges, their corners and the speeds the two passes carry on from them are
        recomputed: each pass stops where its value is this profile's again with the inputs beyond
        unchanged."""
        n = len(poly)
        if n != len(self.poly):
            return None
        edges = []
        for i in changed:
            for e in (i - 1, i):
                if 0 <= e < n - 1 and (not edges or e > edges[-1]):
                    edges.append(e)
        seg, lengths, caps = self.seg[:], self.lengths[:], self.caps[:]
        for e in edges:
            a, b = poly[e], poly[e + 1]
            if _dist(a, b) <= 1e-6:
                return None
            x, y, z = b[0] - a[0], b[1] - a[1], b[2] - a[2]  # _edge, inlined: a trial moves one or two edges
            seg[e], lengths[e] = (x, y, z), math.sqrt(x * x + y * y + z * z)
        corner = 0
        for e in edges:
            for k in (e, e + 1):
                if corner < k < n - 1:
                    caps[k] = _corner_mps(seg[k - 1], seg[k], lengths[k - 1], lengths[k], speed_mps, corner_min_frac, lateral_accel_mps2)
                    corner = k
        last_input = edges[-1] + 1  # beyond it a forward speed's corner and edge are unchanged
        fwd = self.fwd[:]
        k = max(1, edges[0])
        while k < n:
            v = math.sqrt(fwd[k - 1] * fwd[k - 1] + 2.0 * accel_mps2 * lengths[k - 1])
            v = v if v < caps[k] else caps[k]
            if k > last_input and v == fwd[k]:
                break
            fwd[k] = v
            k += 1
        top = min(max(k - 1, edges[-1]), n - 2)  # the highest backward speed whose inputs changed
        u = self.u[:]
        u[-1] = fwd[-1]
        k = top
        while k >= 0:
            v = math.sqrt(u[k + 1] * u[k + 1] + 2.0 * accel_mps2 * lengths[k])
            v = v if v < fwd[k] else fwd[k]
            if k < edges[0] and v == u[k]:
                break
            u[k] = v
            k -= 1
        # edges with a changed speed at either end; the changed edges are among them, since the
        # backward pass runs from top >= edges[-1] down past edges[0]
        retimed = list(range(max(k, 0), top + 1))
        times = self.times[:]
        for e in retimed:
            times[e] = _segment_time_s(lengths[e], u[e], u[e + 1], speed_mps, accel_mps2)
        return _Profile(poly, seg, lengths, caps, fwd, u, times), retimed


def profile_time_s(points_m, speed_mps: float, accel_mps2: float, corner_min_frac: float, lateral_accel_mps2: Optional[float] = None) -> float:
    """Duration of the flight controller's reference along a polyline (``profile_edges``)."""
    return sum(profile_edges(points_m, speed_mps, accel_mps2, corner_min_frac, lateral_accel_mps2)[1])


def flight_polyline(points_m, takes_off: bool, lands: bool, profile: FlightProfileConfig) -> list:
    """The controller's path of a flight through the planned base points (a list of [x, y, z]): vertical
    take-off from a walk start, the fly waypoints, an approach point above a walk end (the descent
    itself is in landing_J)."""
    return _flight_polyline(points_m.tolist() if isinstance(points_m, np.ndarray) else [list(map(float, q)) for q in points_m], takes_off, lands, profile)


def _flight_polyline(pts: list, takes_off: bool, lands: bool, profile: FlightProfileConfig) -> list:
    """``flight_polyline`` of base points given as lists of floats."""
    out = [pts[0]]
    if takes_off:
        out.append([pts[0][0], pts[0][1], pts[0][2] + profile.takeoff_height_m])
    out.extend(pts[1:-1])
    last = pts[-1]
    out.append([last[0], last[1], last[2] + profile.approach_height_m] if lands else last)
    return out


def flight_time_s(costs: CostConfig, points_m, takes_off: bool, lands: bool) -> float:
    """Seconds a flight through ``points_m`` takes: the controller's reference, or length / v_f without a profile."""
    p = costs.flight_profile
    if p is None:
        pts = points_m.tolist() if isinstance(points_m, np.ndarray) else list(points_m)
        return sum(_dist(a, b) for a, b in zip(pts[:-1], pts[1:])) / costs.flight_speed_mps
    return profile_time_s(flight_polyline(points_m, takes_off, lands, p), costs.flight_speed_mps, p.accel_mps2, p.corner_min_frac, p.lateral_accel_mps2)


def _overheads_s(costs: CostConfig) -> tuple[float, float]:
    """(Δt_to, Δt_land): take-off and landing time over cruising d / v_f, on a long straight level flight.

    On a long flight the two ends are independent; an end in the air (start or goal in fly mode)
    ramps in v_f / (2 a), so each overhead is its flight's excess minus that of the other end."""
    if costs.flight_profile is None:
        return 0.0, 0.0
    ends = np.array([[0.0, 0.0, 0.0], [LONG_FLIGHT_M, 0.0, 0.0]])
    cruise_s = LONG_FLIGHT_M / costs.flight_speed_mps
    air_end_s = 0.5 * (flight_time_s(costs, ends, False, False) - cruise_s)
    takeoff_s = flight_time_s(costs, ends, True, False) - cruise_s - air_end_s
    landing_s = flight_time_s(costs, ends, False, True) - cruise_s - air_end_s
    return takeoff_s, landing_s


# ---------------------------------------------------------------- the model
@dataclass(frozen=True)
class EnergyModel:
    """Per-metre and per-event coefficients derived from a CostConfig."""

    walk_J_per_m: float  # c_w = P_w / v_w
    fly_J_per_m: float  # c_f = P_f / v_f
    weight_N: float  # m g
    climb_J_per_m: float  # c_z, per metre climbed in flight (m g by default)
    transition_J: float  # C_t = P_t t_t, one transformation
    takeoff_edge_J: float  # T, the fixed energy of a walk -> fly edge (A*)
    landing_edge_J: float  # L, the fixed energy of a fly -> walk edge (A*)
    config: CostConfig
    # the world's friction regions (mmplan.world.walk_regions): walking pays each piece of an edge
    # at its surface's speed (costs.surfaces); () prices every surface alike
    walk_regions: tuple = ()

    @staticmethod
    def from_config(c: CostConfig) -> "EnergyModel":
        c_t = c.transition_power_W * c.transition_time_s
        dt_to, dt_land = _overheads_s(c)
        return EnergyModel(
            walk_J_per_m=c.walk_power_W / c.walk_speed_mps,
            fly_J_per_m=c.hover_power_W / c.flight_speed_mps,
            weight_N=c.mass_kg * c.gravity_mps2,
            climb_J_per_m=c.mass_kg * c.gravity_mps2 if c.climb_J_per_m is None else float(c.climb_J_per_m),
            transition_J=c_t,
            takeoff_edge_J=c_t + c.takeoff_J + c.hover_power_W * dt_to,
            landing_edge_J=c_t + c.landing_J + c.hover_power_W * dt_land,
            config=c,
        )

    @property
    def change_weight_J(self) -> float:
        """The symmetric weight of a mode change, (T + L) / 2."""
        return 0.5 * (self.takeoff_edge_J + self.landing_edge_J)

    def to_dict(self) -> dict:
        d = self.config.model_dump(mode="json")
        d.update(
            walk_J_per_m=self.walk_J_per_m,
            fly_J_per_m=self.fly_J_per_m,
            weight_N=self.weight_N,
            climb_cost_J_per_m=self.climb_J_per_m,  # the coefficient in use (costs.climb_J_per_m, or m g)
            transition_J=self.transition_J,
            takeoff_edge_J=self.takeoff_edge_J,
            landing_edge_J=self.landing_edge_J,
            formula=(
                "E = sum over walk segments of walk_power_W*length/walk_speed_mps + walk_run_J"
                " + turn_J_per_rad*|turn| for each heading change beyond turn_in_place_rad"
                " + sum over flights of hover_power_W*t_flight + climb_J_per_m*max(dz,0) (mass_kg*gravity_mps2*max(dz,0) if null)"
                " + transitions*transition_power_W*transition_time_s + takeoff_J per walk->fly + landing_J per fly->walk;"
                " t_flight = length/flight_speed_mps, or with flight_profile the controller's trapezoidal reference time"
                " (README, Cost model)"
            ),
        )
        return d


@dataclass(frozen=True)
class EnergyBreakdown:
    walk_J: float  # c_w x walked metres
    fly_J: float  # P_f x flight time (cruise at v_f without a flight profile)
    climb_J: float  # c_z Σ max(Δz, 0) in flight
    transition_J: float  # C_t per transformation, plus takeoff_J / landing_J
    transitions: int
    walk_m: float
    fly_m: float
    turn_J: float = 0.0  # turning in place at walk waypoints
    walk_run_J: float = 0.0  # start and stop of each walk segment
    fly_s: float = 0.0  # flight time priced

    @property
    def total_J(self) -> float:
        return self.walk_J + self.fly_J + self.climb_J + self.transition_J + self.turn_J + self.walk_run_J

    def to_dict(self) -> dict:
        return asdict(self)


EMPTY_BREAKDOWN = EnergyBreakdown(0.0, 0.0, 0.0, 0.0, 0, 0.0, 0.0)


def edge_weights_J(model: EnergyModel, p_a_m: np.ndarray, mode_a: np.ndarray, p_b_m: np.ndarray, mode_b: np.ndarray) -> np.ndarray:
    """Symmetric roadmap weights w (J) of edges a–b; (m, 3) positions, (m,) Mode indices."""
    p_a_m = np.asarray(p_a_m, dtype=float).reshape(-1, 3)
    p_b_m = np.asarray(p_b_m, dtype=float).reshape(-1, 3)
    mode_a = np.asarray(mode_a).reshape(-1)
    mode_b = np.asarray(mode_b).reshape(-1)
    d = np.linalg.norm(p_b_m - p_a_m, axis=1)
    dz = np.abs(p_b_m[:, 2] - p_a_m[:, 2])
    walking = edge_walks(mode_a, mode_b)
    changes = mode_a != mode_b
    flight = model.fly_J_per_m * d + 0.5 * model.climb_J_per_m * dz
    walk = model.walk_J_per_m * d * walk_factors(model.walk_regions, p_a_m, p_b_m)
    return np.where(walking, walk, flight) + np.where(changes, model.change_weight_J, 0.0)


def edge_energy_J(model: EnergyModel, p_a_m, mode_a: int, p_b_m, mode_b: int) -> float:
    """Directed edge energy a → b of the edge model (what A*'s weights sum to, up to the per-query offset)."""
    dx, dy, dz = (float(p_b_m[0]) - float(p_a_m[0]), float(p_b_m[1]) - float(p_a_m[1]), float(p_b_m[2]) - float(p_a_m[2]))
    d = math.sqrt(dx * dx + dy * dy + dz * dz)
    if edge_walks(mode_a, mode_b):
        return model.walk_J_per_m * d * (walk_factor(model.walk_regions, p_a_m, p_b_m) if model.walk_regions else 1.0)
    energy = model.fly_J_per_m * d + model.climb_J_per_m * max(dz, 0.0)
    if mode_a != mode_b:
        energy += model.takeoff_edge_J if mode_a == WALK else model.landing_edge_J
    return energy


def weight_offset_J(model: EnergyModel, z_start_m: float, z_goal_m: float, start_mode: int = WALK, goal_mode: int = WALK) -> float:
    """Directed edge-model energy of a path minus the sum of its symmetric weights."""
    flies = int(goal_mode != WALK) - int(start_mode != WALK)  # take-offs minus landings along any path
    return 0.5 * model.climb_J_per_m * (z_goal_m - z_start_m) + 0.5 * (model.takeoff_edge_J - model.landing_edge_J) * flies


# ---------------------------------------------------------------- paths
def runs_of(walking) -> list[tuple[bool, int, int]]:
    """Maximal runs of edges of one locomotion: (walks, first waypoint, last waypoint)."""
    out: list[tuple[bool, int, int]] = []
    for i, w in enumerate(walking):
        if out and out[-1][0] == bool(w):
            out[-1] = (out[-1][0], out[-1][1], i + 1)
        else:
            out.append((bool(w), i, i + 1))
    return out


def _heading(a, b) -> Optional[float]:
    dx, dy = b[0] - a[0], b[1] - a[1]
    return math.atan2(dy, dx) if math.sqrt(dx * dx + dy * dy) > 1e-6 else None


def _landed_heading(steps: list, heading: Optional[float], rate_radps: float) -> Optional[float]:
    """The heading a flight lands with: from the one it took off with, the reference turns toward each
    of its edges that is at least FLY_HEADING_MIN_FRAC horizontal (``steps``: (that edge's heading,
    the seconds spent on it)), at most ``rate_radps`` for the time spent on it."""
    for target, t in steps:
        if heading is None:
            heading = target
        else:
            heading += max(-rate_radps * t, min(rate_radps * t, math.remainder(target - heading, 2.0 * math.pi)))
    return heading


def _turn_J(costs: CostConfig, before: Optional[float], after: Optional[float]) -> float:
    if before is None or after is None or costs.turn_J_per_rad == 0.0:
        return 0.0
    angle = abs(math.remainder(after - before, 2.0 * math.pi))
    return costs.turn_J_per_rad * angle if angle > costs.turn_in_place_rad else 0.0


def segment_breakdowns(model: EnergyModel, positions_m: np.ndarray, modes: np.ndarray, heading_in: Optional[float] = None) -> list[EnergyBreakdown]:
    """The path's energy per segment (maximal runs of walk or fly edges, as the simulation cuts them);
    a flight carries the fixed terms of its take-off and landing, a walk its turns.  ``heading_in``:
    the heading the robot arrives with at the first waypoint (None: it faces the first edge)."""
    return [b for b, _ in _segments(model, positions_m, modes, heading_in)]


def segment_headings(model: EnergyModel, positions_m: np.ndarray, modes: np.ndarray) -> list[Optional[float]]:
    """The heading the robot arrives with at the start of each segment (``segment_breakdowns``)."""
    return [h for _, h in _segments(model, positions_m, modes, None)]


@dataclass(frozen=True)
class _WalkPiece:
    """One walk edge's share of its segment's energy: what does not depend on the rest of the path."""

    length_m: float
    priced_m: float  # length x the surfaces' walking-time factor (costs.surfaces)
    heading_rad: Optional[float]


class _Flight(NamedTuple):
    """A flight's energy and what its landed heading needs: all fixed by its points and modes (a
    named tuple: refinement makes thousands, and reads the breakdown of few)."""

    terms: tuple  # its six energy terms in EnergyBreakdown.total_J's order
    transitions: int
    length_m: float
    fly_s: float
    first_heading_rad: Optional[float]  # of its first horizontal edge (a path that starts flying faces it)
    last_heading_rad: Optional[float]  # of its last horizontal edge (the landed heading without a flight profile)
    steps: tuple  # (heading, seconds) of the controller's edges it yaws toward (with a flight profile)

    @property
    def breakdown(self) -> EnergyBreakdown:
        _, fly_J, climb_J, fixed_J, _, _ = self.terms
        return EnergyBreakdown(0.0, fly_J, climb_J, fixed_J, self.transitions, 0.0, self.length_m, 0.0, 0.0, self.fly_s)


def _by_surface(model: EnergyModel) -> bool:
    """Whether walking costs differ between the world's surfaces: where all cost alike, walk_factor
    is Σ d·1.0 / Σ d = 1.0 exactly, and an edge's priced length is its length without splitting it."""
    return any(r.speed_factor != 1.0 for r in model.walk_regions)


def _walk_piece(model: EnergyModel, a: list, b: list, by_surface: Optional[bool] = None) -> _WalkPiece:
    """``by_surface``: ``_by_surface(model)``, if the caller knows it."""
    length = _dist(a, b)
    if by_surface is None:
        by_surface = _by_surface(model)
    priced = length * walk_factor(model.walk_regions, a, b) if by_surface else length
    return _WalkPiece(length, priced, _heading(a, b))


class _FlightParts:
    """The per-edge numbers a flight's price sums: a flight of the same modes and number of points
    that differs in a few of them is priced from these, recomputing only what those points change."""

    __slots__ = ("pts", "dists", "rises", "headings", "ups", "downs", "profile", "yaw_steps", "flight")

    def __init__(self, pts, dists, rises, headings, ups, downs, profile, yaw_steps, flight):
        self.pts, self.dists, self.rises, self.headings = pts, dists, rises, headings
        self.ups, self.downs, self.profile, self.yaw_steps, self.flight = ups, downs, profile, yaw_steps, flight


def _yaw_step(d: tuple, t: float) -> Optional[tuple]:
    """(heading, seconds) of a controller edge it yaws toward, None for a steep one."""
    dx, dy, dz = d
    return (math.atan2(dy, dx), t) if math.sqrt(dx * dx + dy * dy) > FLY_HEADING_MIN_FRAC * math.sqrt(dx * dx + dy * dy + dz * dz) else None


def _profile_args(c: CostConfig) -> tuple:
    """The profile's settings as ``_Profile.of`` and ``_Profile.moved`` take them (one place for both callers)."""
    prof = c.flight_profile
    return (c.flight_speed_mps, prof.accel_mps2, prof.corner_min_frac, prof.lateral_accel_mps2)


def _flight(model: EnergyModel, pts: list, ms: list) -> _Flight:
    return _priced_flight(model, pts, ms, None)[0]


def _priced_flight(model: EnergyModel, pts: list, ms: list, base: Optional[_FlightParts]) -> tuple[_Flight, _FlightParts]:
    """A flight's price and its parts; ``base``: the parts of a flight of the same modes and number of
    points, from which only the edges next to the points that differ are priced again (the sums
    are taken over all edges in the same order either way: the same floats)."""
    c = model.config
    n = len(pts)
    if base is None:
        dists, rises, headings = [], [], []
        ups = downs = 0
        for k in range(n - 1):
            a, b = pts[k], pts[k + 1]
            dists.append(_dist(a, b))
            rises.append(max(b[2] - a[2], 0.0))
            headings.append(_heading(a, b))
            ups += ms[k] == WALK and ms[k + 1] != WALK
            downs += ms[k] != WALK and ms[k + 1] == WALK
        changed = None
    else:
        old = base.pts
        changed = [i for i in range(n) if pts[i] != old[i]]
        dists, rises, headings, ups, downs = base.dists[:], base.rises[:], base.headings[:], base.ups, base.downs
        done = -1
        for i in changed:
            for e in (i - 1, i):
                if done < e < n - 1:
                    a, b = pts[e], pts[e + 1]
                    dists[e], rises[e], headings[e] = _dist(a, b), max(b[2] - a[2], 0.0), _heading(a, b)
                    done = e
    length = climb_m = 0  # running sums, as sum() adds them up
    for d in dists:
        length += d
    for r in rises:
        climb_m += r
    first = None
    for h in headings:
        if h is not None:
            first = h
            break
    prof = c.flight_profile
    profile, yaw_steps, steps, last = None, [], (), None
    if prof is not None:
        args = _profile_args(c)
        takes_off = ms[0] == WALK
        poly = _flight_polyline(pts, takes_off, ms[-1] == WALK, prof)
        moved = None
        if base is not None and base.profile is not None:
            # the polyline's points of the changed ones: a take-off point above the first one comes after it
            at = ([0, 1] if takes_off else [0]) if changed and changed[0] == 0 else []
            at += [i + takes_off for i in changed if i > 0]
            moved = base.profile.moved(poly, at, *args) if at else None
        if moved is None:
            profile = _Profile.of(_distinct(poly), *args)
            yaw_steps = [] if profile is None else [_yaw_step(d, t) for d, t in zip(profile.seg, profile.times)]
        else:
            profile, retimed = moved
            yaw_steps = base.yaw_steps[:]
            for e in retimed:
                yaw_steps[e] = _yaw_step(profile.seg[e], profile.times[e])
        fly_s = 0
        for t in [] if profile is None else profile.times:
            fly_s += t
        steps = tuple([s for s in yaw_steps if s is not None])
    else:
        fly_s = length / c.flight_speed_mps
        for h in reversed(headings):
            if h is not None:
                last = h
                break
    fixed = model.transition_J * (ups + downs) + c.takeoff_J * ups + c.landing_J * downs
    terms = (0.0, c.hover_power_W * fly_s, model.climb_J_per_m * climb_m, fixed, 0.0, 0.0)
    flight = _Flight(terms, ups + downs, length, fly_s, first, last, steps)
    return flight, _FlightParts(pts, dists, rises, headings, ups, downs, profile, yaw_steps, flight)


class _TrialFlight:
    """The trial moves of a window's waypoints ``changed`` (refinement prices a waypoint's 8 or 26
    compass steps one after another): the segments they touch and, when the flight they lie in has a
    profile, what its price shares across them.  Each trial's flight is priced from the window's as
    ``_priced_flight`` would price it (``_Profile.moved``), but its running sums of climb and time and
    its landed heading start from the window's values before the first edge whose value can
    differ, and are carried on over the later edges in order: the same operations on the same values."""

    __slots__ = ("base", "changed", "first", "last", "segment", "walks", "parts", "start", "at", "profile_edges", "edges", "climb", "first_heading", "arrival", "times", "headings", "args")

    def __init__(self, base: "_Window", changed: list, first: int, last: int, segment: int):
        self.base, self.changed, self.first, self.last, self.segment = base, changed, first, last, segment
        self.walks: dict[int, list] = {}  # a walk segment after the touched ones -> its pieces

    def share(self, model: EnergyModel, parts: _FlightParts, start: int, arrival: Optional[float]) -> None:
        prof = model.config.flight_profile
        self.parts, self.start = parts, start
        self.args = _profile_args(model.config)  # every trial's _Profile.moved takes them
        n = len(parts.pts)
        ch = [k - start for k in self.changed]
        takes_off = self.base.modes[start] == WALK
        at = ([0, 1] if takes_off else [0]) if ch[0] == 0 else []
        self.at = at + [k + takes_off for k in ch if k > 0]  # the profile's points of the changed ones
        last_edge = len(parts.profile.poly) - 2
        self.profile_edges = {e for k in self.at for e in (k - 1, k) if 0 <= e <= last_edge}  # the profile's edges they move
        edges = []
        for k in ch:
            for e in (k - 1, k):
                if 0 <= e < n - 1 and (not edges or e > edges[-1]):
                    edges.append(e)
        self.edges = edges
        e0 = edges[0]
        climb_m = 0  # the running sum before the first changed edge, as _priced_flight adds it up
        for r in parts.rises[:e0]:
            climb_m += r
        self.climb = climb_m
        self.first_heading = next((h for h in parts.headings[:e0] if h is not None), None)
        # the landed heading is a fold over the profile's edges from the heading the flight is entered with
        self.arrival = parts.flight.first_heading_rad if arrival is None else arrival
        fly_s, heading = 0, self.arrival
        times, headings = [fly_s], [heading]
        for t, step in zip(parts.profile.times, parts.yaw_steps):
            fly_s += t
            if step is not None:
                heading = _landed_heading((step,), heading, prof.yaw_rate_radps)
            times.append(fly_s)
            headings.append(heading)
        self.times, self.headings = times, headings

    def priced(self, model: EnergyModel, points_m: list, arrival: Optional[float], onward: bool) -> Optional[tuple]:
        """(The six energy terms, the heading it lands with) of the flight in a trial window, or None
        where the profile cannot be taken from the window's (``_segment`` prices it then)."""
        c = model.config
        prof = c.flight_profile
        parts, start, e0 = self.parts, self.start, self.edges[0]
        pts = points_m[start : start + len(parts.pts)]
        rises = parts.rises[e0:]  # from the first edge that can change on
        headings = None if self.first_heading is not None else parts.headings[e0:]
        for e in self.edges:
            a, b = pts[e], pts[e + 1]
            rises[e - e0] = max(b[2] - a[2], 0.0)
            if headings is not None:
                headings[e - e0] = _heading(a, b)
        # reduce(add, ...) adds left to right, as _priced_flight's loops do
        climb_m = reduce(add, rises, self.climb)
        modes = self.base.modes
        poly = _flight_polyline(pts, modes[start] == WALK, modes[start + len(pts) - 1] == WALK, prof)
        moved = parts.profile.moved(poly, self.at, *self.args)
        if moved is None:
            return None
        profile, retimed = moved
        r0, r1 = retimed[0], retimed[-1] + 1
        times, seg = profile.times, profile.seg
        fly_s = reduce(add, times[r0:], self.times[r0])
        terms = (0.0, c.hover_power_W * fly_s, model.climb_J_per_m * climb_m, parts.flight.terms[3], 0.0, 0.0)
        if not onward:
            return terms, None
        if arrival is None:  # the path starts with this flight: the start faces its first edge
            arrival = self.first_heading if headings is None else next((h for h in headings if h is not None), None)
        yaw = parts.yaw_steps
        # a retimed edge's heading, and whether it has one, are the window's unless the edge moved
        moved_edges = self.profile_edges
        steps = []
        for e in range(r0, r1):
            step = _yaw_step(seg[e], times[e]) if e in moved_edges else None if yaw[e] is None else (yaw[e][0], times[e])
            if step is not None:
                steps.append(step)
        steps += [step for step in yaw[r1:] if step is not None]
        if arrival == self.arrival:  # the fold over the edges before r0 as the window's
            heading = self.headings[r0]
        else:
            heading, steps = arrival, [step for step in yaw[:r0] if step is not None] + steps
        return terms, _landed_heading(steps, heading, prof.yaw_rate_radps)


class _Window:
    """A path priced from scratch, segment by segment: its six running sums before each segment and
    the heading each is entered with."""

    __slots__ = ("points", "modes", "heading_in", "runs", "terms", "arrivals", "sums", "total_J")

    def __init__(self, points, modes, heading_in, runs, terms, arrivals, sums, total_J):
        self.points, self.modes, self.heading_in, self.runs = points, modes, heading_in, runs
        self.terms, self.arrivals, self.sums, self.total_J = terms, arrivals, sums, total_J


class PathPricer:
    """``path_energy(...).total_J`` and ``segment_headings`` for one model, remembering each walk edge's and each
    flight's share: a caller that prices many paths differing in a few waypoints (refinement) pays
    only for the edges and flights that changed.  Same numbers, bit for bit, as the plain functions
    (the same operations in the same order on the same values)."""

    def __init__(self, model: EnergyModel):
        self.model = model
        self._pieces: dict[tuple, _WalkPiece] = {}
        self._by_surface = _by_surface(model)  # asked for every new walk edge
        self._flights: dict[tuple, list] = {}  # (number of points, modes) -> the last such flights priced, newest first
        self._runs: dict[tuple, list] = {}
        self._window: Optional[_Window] = None  # the last path priced from scratch
        self._trial: Optional[_TrialFlight] = None  # what the trials moving the same points of it share

    def walk_piece(self, a: list, b: list) -> _WalkPiece:
        key = (*a, *b)
        piece = self._pieces.get(key)
        if piece is None:
            piece = self._pieces[key] = _walk_piece(self.model, a, b, self._by_surface)
        return piece

    def flight(self, pts: list, ms: list) -> _Flight:
        """One of the last FLIGHTS_KEPT flights of its shape again, or priced from the newest of them:
        a trial move differs from it in a point or two."""
        key = tuple(map(tuple, pts))  # a caller's lists may change after the call
        recent = self._flights.setdefault((len(pts), tuple(ms)), [])
        for parts in recent:
            if parts.pts == key:
                return parts.flight
        f, parts = _priced_flight(self.model, key, ms, recent[0] if recent else None)
        recent.insert(0, parts)
        del recent[FLIGHTS_KEPT:]
        return f

    def runs(self, m: list) -> list:
        key = tuple(m)
        runs = self._runs.get(key)
        if runs is None:
            runs = self._runs[key] = _runs_of_modes(m)
        return runs

    def total_J(self, points_m: list, modes: list, heading_in: Optional[float] = None) -> float:
        """``path_energy(...).total_J`` of waypoints given as lists of floats and modes as a list of
        ints: the same six sums in the same order, without the rest.  A path that differs from the
        last one priced from scratch in at most MOVED_MAX waypoints (a trial move) starts from that
        one's sums before the first segment they touch, and takes its segments over once past them
        and entered with the same heading."""
        base = self._window
        if base is None or len(points_m) != len(base.points) or modes != base.modes or heading_in != base.heading_in or len(points_m) < 2:
            return self._priced_window(points_m, modes, heading_in)
        old = base.points
        changed = [k for k in range(len(points_m)) if points_m[k] != old[k]]
        if not changed:
            return base.total_J
        if len(changed) > MOVED_MAX:  # not a trial of the path remembered: price it whole and remember it instead
            return self._priced_window(points_m, modes, heading_in)
        runs = base.runs
        trial = self._trial
        if trial is None or trial.base is not base or trial.changed != changed:
            trial = self._trial = self._trial_flight(base, changed)
        s, last_touched = trial.first, trial.last  # the segments holding the first and the last changed waypoint
        walk, fly, climb, transition, turn, run = base.sums[s]
        arrival = base.arrivals[s]
        priced = []
        for s in range(s, len(runs)):
            if s > last_touched and arrival == base.arrivals[s]:  # the rest as before
                priced.extend(base.terms[s:])
                break
            walks, i, j = runs[s]
            priced_here = trial.priced(self.model, points_m, arrival, s < len(runs) - 1) if s == trial.segment else None
            if priced_here is not None:
                terms, arrival = priced_here
            elif walks and s > last_touched:  # entered with another heading: its edges are the window's
                pieces = trial.walks.get(s)
                if pieces is None:
                    pieces = trial.walks[s] = [self.walk_piece(a, b) for a, b in zip(points_m[i:j], points_m[i + 1 : j + 1])]
                terms, _, arrival = _walk_terms(self.model, pieces, arrival)
            else:
                terms, _, arrival = _segment(self.model, points_m, modes, walks, i, j, arrival, self, s < len(runs) - 1)
            priced.append(terms)
        for walk_J, fly_J, climb_J, transition_J, turn_J, run_J in priced:
            walk += walk_J
            fly += fly_J
            climb += climb_J
            transition += transition_J
            turn += turn_J
            run += run_J
        return float(walk + fly + climb + transition + turn + run)

    def trial_energies_J(self, points_m: np.ndarray, modes: np.ndarray, heading_in: Optional[float], ks: tuple, moved: np.ndarray) -> np.ndarray:
        """(D,) energies of the path with waypoints ``ks`` at ``moved[d]`` ((D, len(ks), 3)) for each trial d:
        ``total_J`` of each in turn (each a trial of the path priced last from scratch)."""
        window, mw = _as_lists(points_m, modes)
        energies = []
        for trial in np.asarray(moved, dtype=float).tolist():
            for k, q in zip(ks, trial):
                window[k] = q
            energies.append(self.total_J(window, mw, heading_in))
        return np.array(energies)

    def _priced_window(self, points_m: list, modes: list, heading_in: Optional[float]) -> float:
        """``total_J`` from scratch, remembered segment by segment for the trial moves that follow."""
        runs = self.runs(modes) if len(points_m) >= 2 else []
        walk = fly = climb = transition = turn = run = 0  # each starts as sum() does
        sums, terms_of, arrivals = [(0, 0, 0, 0, 0, 0)], [], []
        arrival = heading_in
        for s, (walks, i, j) in enumerate(runs):
            arrivals.append(arrival)
            terms, _, arrival = _segment(self.model, points_m, modes, walks, i, j, arrival, self, s < len(runs) - 1)
            walk_J, fly_J, climb_J, transition_J, turn_J, run_J = terms
            walk += walk_J
            fly += fly_J
            climb += climb_J
            transition += transition_J
            turn += turn_J
            run += run_J
            terms_of.append(terms)
            sums.append((walk, fly, climb, transition, turn, run))
        total = float(walk + fly + climb + transition + turn + run)
        self._window = _Window([q[:] for q in points_m], list(modes), heading_in, runs, terms_of, arrivals, sums, total)
        return total

    def _trial_flight(self, base: _Window, changed: list) -> "_TrialFlight":
        """What the trial moves of ``base``'s waypoints ``changed`` share: the segments they touch and,
        when they lie in one flight of a flight profile, that flight's sums and landed heading before
        the first edge they can change."""
        runs = base.runs
        first = 0
        while runs[first][2] < changed[0]:
            first += 1
        last = first
        while last + 1 < len(runs) and runs[last + 1][1] <= changed[-1]:
            last += 1
        segment, parts = -1, None
        if self.model.config.flight_profile is not None:
            for s in range(first, last + 1):
                walks, i, j = runs[s]
                if not walks and i <= changed[0] and changed[-1] <= j:
                    pts, ms = base.points[i : j + 1], base.modes[i : j + 1]
                    parts = self._flight_parts(pts, ms)
                    segment = s if parts.profile is not None else -1
                    break
        trial = _TrialFlight(base, changed, first, last, segment)
        if segment >= 0:
            trial.share(self.model, parts, runs[segment][1], base.arrivals[segment])
        return trial

    def _flight_parts(self, pts: list, ms: list) -> _FlightParts:
        """The remembered parts of a flight, priced now if none are."""
        key = tuple(map(tuple, pts))
        for parts in self._flights.get((len(pts), tuple(ms)), ()):
            if parts.pts == key:
                return parts
        self.flight(pts, ms)
        return self._flights[(len(pts), tuple(ms))][0]

    def segment_headings(self, positions_m, modes) -> list[Optional[float]]:
        return [t[3] for t in _terms(self.model, *_as_lists(positions_m, modes), None, self)]


def _as_lists(positions_m, modes) -> tuple[list, list]:
    """Waypoints as lists of floats and modes as a list of ints."""
    return np.asarray(positions_m, dtype=float).reshape(-1, 3).tolist(), np.asarray(modes).reshape(-1).astype(np.int64).tolist()


def _runs_of_modes(m: list) -> list:
    return runs_of([m[k] == WALK and m[k + 1] == WALK for k in range(len(m) - 1)])


def _terms(model: EnergyModel, p: list, m: list, heading_in: Optional[float], memo: Optional[PathPricer] = None):
    """Per segment: (walks, its six energy terms in EnergyBreakdown.total_J's order, its _Flight or,
    for a walk, its length, the heading it is entered with)."""
    if len(p) < 2:
        return
    arrival: Optional[float] = heading_in  # heading at the end of the previous segment
    runs = _runs_of_modes(m) if memo is None else memo.runs(m)
    for s, (walks, i, j) in enumerate(runs):
        terms, extra, out = _segment(model, p, m, walks, i, j, arrival, memo, s < len(runs) - 1)
        yield walks, terms, extra, arrival
        arrival = out


def _segment(model: EnergyModel, p: list, m: list, walks: bool, i: int, j: int, arrival: Optional[float], memo: Optional[PathPricer], onward: bool) -> tuple:
    """The segment of waypoints i..j entered with heading ``arrival``: (its six energy terms, its
    _Flight or, for a walk, its length, the heading it ends with; for a flight only when ``onward``,
    a segment following it)."""
    c = model.config
    pts = p[i : j + 1]
    if walks:
        pairs = zip(pts[:-1], pts[1:])
        pieces = [_walk_piece(model, a, b) for a, b in pairs] if memo is None else [memo.walk_piece(a, b) for a, b in pairs]
        return _walk_terms(model, pieces, arrival)
    flight = _flight(model, pts, m[i : j + 1]) if memo is None else memo.flight(pts, m[i : j + 1])
    if not onward:
        return flight.terms, flight, None
    if arrival is None:  # the path starts with this flight: the start faces its first edge
        arrival = flight.first_heading_rad
    if c.flight_profile is not None:
        arrival = _landed_heading(flight.steps, arrival, c.flight_profile.yaw_rate_radps)
    elif flight.last_heading_rad is not None:
        arrival = flight.last_heading_rad
    return flight.terms, flight, arrival


def _walk_terms(model: EnergyModel, pieces: list, arrival: Optional[float]) -> tuple:
    """``_segment`` of a walk made of ``pieces`` (its edges' _WalkPiece) entered with heading ``arrival``."""
    c = model.config
    heading, turn_J = arrival, 0.0
    length = priced_m = 0  # running sums, as sum() adds them up
    for piece in pieces:
        if piece.heading_rad is not None:
            turn_J += _turn_J(c, heading, piece.heading_rad)
            heading = piece.heading_rad
        length += piece.length_m
        # each piece at its surface's trot (costs.surfaces); the plain length when every surface walks alike
        priced_m += piece.priced_m
    run_J = c.walk_run_J if length > 0.0 else 0.0  # standing still (a goal at the start) neither starts nor stops
    return (model.walk_J_per_m * priced_m, 0.0, 0.0, 0.0, turn_J, run_J), length, heading


def _breakdown(t: tuple) -> EnergyBreakdown:
    walks, terms, extra, _ = t
    if not walks:
        return extra.breakdown
    walk_J, _, _, _, turn_J, run_J = terms
    return EnergyBreakdown(walk_J, 0.0, 0.0, 0.0, 0, extra, 0.0, turn_J, run_J, 0.0)


def _segments(model: EnergyModel, positions_m, modes, heading_in: Optional[float]) -> list[tuple[EnergyBreakdown, Optional[float]]]:
    return [(_breakdown(t), t[3]) for t in _terms(model, *_as_lists(positions_m, modes), heading_in)]


def segment_energies_J(model: EnergyModel, positions_m: np.ndarray, modes: np.ndarray) -> list[float]:
    """Energy of each segment (``segment_breakdowns``), start to goal."""
    return [b.total_J for b in segment_breakdowns(model, positions_m, modes)]


def path_energy(model: EnergyModel, positions_m: np.ndarray, modes: np.ndarray, heading_in: Optional[float] = None) -> EnergyBreakdown:
    """Directed energy of a waypoint sequence, term by term (the number the planner reports)."""
    return _total(segment_breakdowns(model, positions_m, modes, heading_in))


def _total(parts: list[EnergyBreakdown]) -> EnergyBreakdown:
    if not parts:
        return EMPTY_BREAKDOWN
    return EnergyBreakdown(
        walk_J=sum(b.walk_J for b in parts),
        fly_J=sum(b.fly_J for b in parts),
        climb_J=sum(b.climb_J for b in parts),
        transition_J=sum(b.transition_J for b in parts),
        transitions=sum(b.transitions for b in parts),
        walk_m=sum(b.walk_m for b in parts),
        fly_m=sum(b.fly_m for b in parts),
        turn_J=sum(b.turn_J for b in parts),
        walk_run_J=sum(b.walk_run_J for b in parts),
        fly_s=sum(b.fly_s for b in parts),
    )


def min_transitions(mode: int, z_m: float, goal_mode: int, goal_z_m: float, tol_m: float = 1e-6) -> int:
    """Fewest walk↔fly changes any path needs: walking never changes height."""
    if mode != goal_mode:
        return 1
    if mode == WALK and abs(goal_z_m - z_m) > tol_m:
        return 2
    return 0


def heuristic_J(model: EnergyModel, p_m, mode: int, goal_m, goal_mode: int) -> float:
    """Admissible lower bound of the symmetric weights from a state to the goal.

    The paper's heuristic walks the horizontal distance H and flies the
    height difference V vertically.  That overestimates when flying a
    diagonal is cheaper, so take the cheapest split instead: fly h_f of the
    horizontal distance together with the climb and walk the rest,

        min over h_f ∈ [0, H] of  c_w (H − h_f) + c_f √(h_f² + V²),

    attained at h_f* = V c_w / √(c_f² − c_w²) (clamped to H; h_f* = H when
    c_w ≥ c_f), plus ½ c_z |V| and (T + L)/2 times the fewest transitions.  Every
    path needs at least |V| of vertical flight and covers H horizontally, and
    flight segments that together cover (h_f, V) are at least √(h_f² + V²)
    long (triangle inequality), so this never exceeds the true cost-to-go.
    """
    p = np.asarray(p_m, dtype=float)
    g = np.asarray(goal_m, dtype=float)
    horizontal = float(np.hypot(g[0] - p[0], g[1] - p[1]))
    vertical = abs(float(g[2] - p[2]))
    cw, cf = model.walk_J_per_m * cheapest_walk_factor(model.walk_regions), model.fly_J_per_m
    if cw >= cf:
        motion = cf * float(np.hypot(horizontal, vertical))
    else:
        h_f = min(horizontal, vertical * cw / float(np.sqrt(cf * cf - cw * cw)))
        motion = cw * (horizontal - h_f) + cf * float(np.hypot(h_f, vertical))
    return motion + 0.5 * model.climb_J_per_m * vertical + model.change_weight_J * min_transitions(mode, float(p[2]), goal_mode, float(g[2]))


def heuristics_J(model: EnergyModel, positions_m: np.ndarray, modes: np.ndarray, goal_m, goal_mode: int, tol_m: float = 1e-6) -> np.ndarray:
    """``heuristic_J`` of every state (n,) of (n, 3) positions to one goal, the same floats.

    A* asks for nearly every roadmap state's heuristic, and the per-call form re-derives the
    cheapest walking factor over all friction regions each time; here the same operations run in
    the same order on arrays (elementwise IEEE ops, so each entry equals the scalar one bit for bit).
    """
    p = np.asarray(positions_m, dtype=float).reshape(-1, 3)
    g = np.asarray(goal_m, dtype=float)
    modes = np.asarray(modes)
    horizontal = np.hypot(g[0] - p[:, 0], g[1] - p[:, 1])
    vertical = np.abs(g[2] - p[:, 2])
    cw, cf = model.walk_J_per_m * cheapest_walk_factor(model.walk_regions), model.fly_J_per_m
    if cw >= cf:
        motion = cf * np.hypot(horizontal, vertical)
    else:
        h_f = np.minimum(horizontal, vertical * cw / float(np.sqrt(cf * cf - cw * cw)))
        motion = cw * (horizontal - h_f) + cf * np.hypot(h_f, vertical)
    # min_transitions per state: 1 across modes, 2 for walking to another height, else 0
    changes = np.where(modes != goal_mode, 1.0, np.where((modes == WALK) & (np.abs(g[2] - p[:, 2]) > tol_m), 2.0, 0.0))
    return motion + 0.5 * model.climb_J_per_m * vertical + model.change_weight_J * changes
