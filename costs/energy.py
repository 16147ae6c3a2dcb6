"""The paper's energy model as pure functions (numpy in, numpy out).

Directed edge energy (a → b, d = |p_b − p_a|, Δz = z_b − z_a):

- walk edge:     C_w = P_w · d / v_w                       (∫P_j dt at the trot speed)
- fly edge:      C_f = P_f · d / v_f + m g · max(Δz, 0)    (paper eq. C_f; descent recovers nothing)
- transition:    C_t = P_t · t_t for each walk↔fly change, charged on the edge whose ends differ in mode

Descent is charged as hovering flight (P_f·d/v_f) and recovers no potential
energy, so every directed edge energy is non-negative.

OMPL's PRM stores one weight per undirected edge, so the roadmap weight is the
symmetric part  w = C_w + P_f·d/v_f + ½·m g·|Δz| + C_t.  Height changes only
happen in flight, and along any path Σ max(Δz, 0) = (Σ|Δz| + z_goal − z_start)/2,
so the true directed energy of a path is Σ w + ½·m g·(z_goal − z_start):
a constant per query, which leaves A*'s choice of path unchanged.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from mmplan.config import CostConfig
from mmplan.costs.surfaces import cheapest_walk_factor, walk_factor, walk_factors
from mmplan.modes import Mode

WALK = Mode.WALK.index
FLY = Mode.FLY.index


def edge_walks(mode_a, mode_b):
    """The one rule for an edge's locomotion: it walks only if both ends walk (else it flies).

    Mode indices, scalars or numpy arrays (then elementwise)."""
    if isinstance(mode_a, np.ndarray) or isinstance(mode_b, np.ndarray):
        return (np.asarray(mode_a) == WALK) & (np.asarray(mode_b) == WALK)
    return mode_a == WALK and mode_b == WALK


@dataclass(frozen=True)
class EnergyModel:
    """Per-metre and per-event coefficients derived from a CostConfig."""

    walk_J_per_m: float  # P_w / v_w
    fly_J_per_m: float  # P_f / v_f
    weight_N: float  # m g
    transition_J: float  # P_t t_t
    config: CostConfig
    # the world's friction regions (mmplan.world.walk_regions): walking pays each piece of an edge
    # at its surface's speed (costs.surfaces); () prices every surface alike
    walk_regions: tuple = ()

    @staticmethod
    def from_config(c: CostConfig) -> "EnergyModel":
        return EnergyModel(
            walk_J_per_m=c.walk_power_W / c.walk_speed_mps,
            fly_J_per_m=c.hover_power_W / c.flight_speed_mps,
            weight_N=c.mass_kg * c.gravity_mps2,
            transition_J=c.transition_power_W * c.transition_time_s,
            config=c,
        )

    def to_dict(self) -> dict:
        d = self.config.model_dump()
        d.update(
            walk_J_per_m=self.walk_J_per_m,
            fly_J_per_m=self.fly_J_per_m,
            weight_N=self.weight_N,
            transition_J=self.transition_J,
            formula=(
                "E = sum over walk edges of walk_power_W*d/walk_speed_mps"
                " + sum over fly edges of hover_power_W*d/flight_speed_mps + mass_kg*gravity_mps2*max(dz,0)"
                " + transitions*transition_power_W*transition_time_s"
            ),
        )
        return d


@dataclass(frozen=True)
class EnergyBreakdown:
    walk_J: float
    fly_J: float  # hover/cruise part, P_f d / v_f
    climb_J: float  # m g Σ max(Δz, 0), part of the flight energy
    transition_J: float
    transitions: int
    walk_m: float
    fly_m: float

    @property
    def total_J(self) -> float:
        return self.walk_J + self.fly_J + self.climb_J + self.transition_J

    def to_dict(self) -> dict:
        return asdict(self)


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
    flight = model.fly_J_per_m * d + 0.5 * model.weight_N * dz
    walk = model.walk_J_per_m * d * walk_factors(model.walk_regions, p_a_m, p_b_m)
    return np.where(walking, walk, flight) + np.where(changes, model.transition_J, 0.0)


def path_energy(model: EnergyModel, positions_m: np.ndarray, modes: np.ndarray) -> EnergyBreakdown:
    """Directed energy of a waypoint sequence, term by term (the number a user checks)."""
    p = np.asarray(positions_m, dtype=float).reshape(-1, 3)
    m = np.asarray(modes).reshape(-1)
    if len(p) < 2:
        return EnergyBreakdown(0.0, 0.0, 0.0, 0.0, 0, 0.0, 0.0)
    d = np.linalg.norm(np.diff(p, axis=0), axis=1)
    dz = np.diff(p[:, 2])
    walking = edge_walks(m[:-1], m[1:])
    transitions = int(np.count_nonzero(m[:-1] != m[1:]))
    walk_m = float(d[walking].sum())
    fly_m = float(d[~walking].sum())
    factors = walk_factors(model.walk_regions, p[:-1][walking], p[1:][walking])
    return EnergyBreakdown(
        walk_J=model.walk_J_per_m * float(np.sum(d[walking] * factors)),
        fly_J=model.fly_J_per_m * fly_m,
        climb_J=model.weight_N * float(np.maximum(dz[~walking], 0.0).sum()),
        transition_J=model.transition_J * transitions,
        transitions=transitions,
        walk_m=walk_m,
        fly_m=fly_m,
    )


def edge_energy_J(model: EnergyModel, p_a_m, mode_a: int, p_b_m, mode_b: int) -> float:
    """Directed energy of one edge a → b, the scalar twin of ``path_energy`` for hot loops."""
    dx, dy, dz = (float(p_b_m[0]) - float(p_a_m[0]), float(p_b_m[1]) - float(p_a_m[1]), float(p_b_m[2]) - float(p_a_m[2]))
    d = math.sqrt(dx * dx + dy * dy + dz * dz)
    if edge_walks(mode_a, mode_b):
        return model.walk_J_per_m * d * (walk_factor(model.walk_regions, p_a_m, p_b_m) if model.walk_regions else 1.0)
    energy = model.fly_J_per_m * d + model.weight_N * max(dz, 0.0)
    return energy + (model.transition_J if mode_a != mode_b else 0.0)


def weight_offset_J(model: EnergyModel, z_start_m: float, z_goal_m: float) -> float:
    """Directed path energy minus the sum of its symmetric weights: ½ m g (z_goal − z_start)."""
    return 0.5 * model.weight_N * (z_goal_m - z_start_m)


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
    c_w ≥ c_f), plus ½ m g |V| and C_t times the fewest transitions.  Every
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
    return motion + 0.5 * model.weight_N * vertical + model.transition_J * min_transitions(mode, float(p[2]), goal_mode, float(g[2]))
