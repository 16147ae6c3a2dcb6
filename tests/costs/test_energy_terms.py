"""The calibrated terms of the cost model: turns, walk starts, the flight profile, take-off and
landing -- priced at path level, and the edge model A* optimises kept exact."""

import math

import numpy as np
import pytest
import scipy.sparse as sp
from scipy.sparse.csgraph import dijkstra
from scipy.spatial import cKDTree

from mmplan.config import CostConfig, FlightProfileConfig
from mmplan.costs.energy import (
    EnergyModel, edge_energy_J, edge_weights_J, flight_time_s, heuristic_J, path_energy, profile_time_s, segment_breakdowns, weight_offset_J,
)
from mmplan.modes import Mode
from mmplan.sim.control_fly import PolylineReference
from tests.energy_formula import envelope_time_s, readme_energy_J

W, F = Mode.WALK.index, Mode.FLY.index
PROFILE = FlightProfileConfig(accel_mps2=0.8, takeoff_height_m=0.3, approach_height_m=0.3, corner_min_frac=0.25)
COSTS = CostConfig(
    walk_power_W=31.0, hover_power_W=916.0, transition_time_s=3.6, transition_power_W=10.0, climb_J_per_m=7.0,
    takeoff_J=90.0, landing_J=1000.0, walk_run_J=24.0, turn_J_per_rad=50.0, flight_profile=PROFILE,
)
MODEL = EnergyModel.from_config(COSTS)


def _reference_time_s(points, speed, accel, lateral_accel, dt=1e-3):
    ref = PolylineReference(np.asarray(points, float), speed, accel, lateral_accel)
    n = 0
    while not ref.done:
        ref.advance(dt)
        n += 1
    return n * dt


@pytest.mark.parametrize("points", [
    [[0, 0, 0], [0, 0, 0.3], [5, 0, 0.3]],
    [[0, 0, 0], [0, 0, 0.3], [2, 0, 0.3], [2, 1.5, 1.0], [0.5, 2, 1.2], [4, 4, 0.3]],
    [[0, 0, 0], [0.2, 0, 0.1]],  # too short to reach cruise speed
    [[0, 0, 1]] + [[2 + 0.3 * math.sin(a), 0.3 - 0.3 * math.cos(a), 1] for a in np.linspace(0, math.pi / 2, 9)] + [[2.3, 3, 1]],  # a corner rounded by 8 short edges
])
@pytest.mark.parametrize("lateral_accel", [None, 3.58, 0.5])
def test_profile_time_is_the_flight_controllers_reference(points, lateral_accel):
    pts = np.array(points, float)
    t = profile_time_s(pts, 1.0, 0.8, 0.25, lateral_accel)
    assert t == pytest.approx(_reference_time_s(pts, 1.0, 0.8, lateral_accel), abs=0.02)  # the controller's own reference, stepped
    assert t == pytest.approx(envelope_time_s([tuple(p) for p in points], 1.0, 0.8, 0.25, lateral_accel), rel=1e-7)  # the README's integral


def test_a_straight_flight_takes_its_trapezoid_and_a_corner_costs_time():
    a, b = np.zeros(3), np.array([6.0, 0.0, 0.0])
    t = flight_time_s(COSTS, np.array([a, b]), False, False)
    assert t == pytest.approx(6.0 / 1.0 + 1.0 / 0.8)  # d / v + v / a for the two ramps
    corner = flight_time_s(COSTS, np.array([a, [3.0, 0.0, 0.0], [3.0, 3.0, 0.0]]), False, False)
    assert corner > t  # same length, slowed at the 90 degree corner
    # without a profile (the paper): d / v_f
    assert flight_time_s(CostConfig(), np.array([a, b]), True, True) == pytest.approx(6.0)


def test_turns_cost_per_radian_beyond_the_walked_through_angle():
    straight = path_energy(MODEL, np.array([[0, 0, 0], [2, 0, 0], [4, 0, 0.0]]), np.array([W, W, W]))
    assert straight.turn_J == 0.0 and straight.walk_run_J == 24.0
    square = path_energy(MODEL, np.array([[0, 0, 0], [2, 0, 0], [2, 2, 0.0]]), np.array([W, W, W]))
    assert square.turn_J == pytest.approx(50.0 * math.pi / 2)
    assert square.total_J == pytest.approx(straight.total_J + 50.0 * math.pi / 2)
    small = path_energy(MODEL, np.array([[0, 0, 0], [2, 0, 0], [4, 0.6, 0.0]]), np.array([W, W, W]))  # 16.7 deg < 0.35 rad
    assert small.turn_J == 0.0
    back = path_energy(MODEL, np.array([[0, 0, 0], [2, 0, 0], [0, 0.001, 0.0]]), np.array([W, W, W]))
    assert back.turn_J == pytest.approx(50.0 * math.pi, rel=1e-3)


def test_a_walk_after_a_landing_turns_from_the_heading_the_flight_arrived_with():
    p = np.array([[0, 0, 0], [2, 0, 1.0], [4, 0, 0], [4, 3, 0.0]])
    m = np.array([W, F, W, W])
    walk_after = segment_breakdowns(MODEL, p, m)[-1]
    assert walk_after.turn_J == pytest.approx(50.0 * math.pi / 2)  # flew +x, walks +y
    aligned = segment_breakdowns(MODEL, np.array([[0, 0, 0], [2, 0, 1.0], [4, 0, 0], [7, 0, 0.0]]), m)[-1]
    assert aligned.turn_J == 0.0


def test_take_off_and_landing_are_charged_on_their_own_edges():
    p = np.array([[0, 0, 0], [3, 0, 1.0], [6, 0, 0]])
    c_t = 10.0 * 3.6
    up = path_energy(MODEL, p[:2], np.array([W, F]))
    down = path_energy(MODEL, p[1:], np.array([F, W]))
    both = path_energy(MODEL, p, np.array([W, F, W]))
    assert up.transition_J == pytest.approx(c_t + 90.0) and down.transition_J == pytest.approx(c_t + 1000.0)
    assert both.transition_J == pytest.approx(2 * c_t + 1090.0) and both.transitions == 2
    assert both.climb_J == pytest.approx(7.0 * 1.0)  # the calibrated climb cost, not m g
    assert both.fly_J == pytest.approx(916.0 * both.fly_s)
    assert both.fly_s == pytest.approx(flight_time_s(COSTS, p, True, True))
    # the edge model: T and L carry the controller's take-off and landing overheads
    assert edge_energy_J(MODEL, p[0], W, p[1], F) > edge_energy_J(MODEL, p[0], F, p[1], F) + c_t + 90.0
    assert edge_energy_J(MODEL, p[1], F, p[2], W) - edge_energy_J(MODEL, p[1], F, p[2], F) == pytest.approx(MODEL.landing_edge_J)


def test_breakdown_sums_to_the_readme_formula_on_a_mixed_path():
    p = np.array([[0, 0, 0], [2, 0, 0], [2, 2, 0], [3, 2, 1.5], [5, 3, 2.0], [6, 4, 1.0], [8, 4, 1.0], [8, 6, 1.0]], float)
    m = np.array([W, W, W, F, F, W, W, W])
    e = path_energy(MODEL, p, m)
    readme = readme_energy_J(COSTS, [(tuple(q), "walk" if k == W else "fly") for q, k in zip(p, m)])
    assert e.total_J == pytest.approx(readme["total_J"], rel=1e-7)
    assert (e.walk_J, e.turn_J, e.walk_run_J, e.climb_J, e.transition_J) == pytest.approx(
        (readme["walk_J"], readme["turn_J"], readme["walk_run_J"], readme["climb_J"], readme["transition_J"]), rel=1e-9)
    assert sum(b.total_J for b in segment_breakdowns(MODEL, p, m)) == pytest.approx(e.total_J, rel=1e-12)
    assert len(segment_breakdowns(MODEL, p, m)) == 3


def test_asymmetric_take_off_and_landing_keep_the_weights_exact():
    assert MODEL.takeoff_edge_J != MODEL.landing_edge_J
    rng = np.random.default_rng(1)
    for _ in range(200):
        n = int(rng.integers(2, 8))
        p = rng.uniform(0, 5, (n, 3))
        m = rng.integers(0, 2, n)
        for i in range(1, n):  # walking never changes height
            if m[i] == W and m[i - 1] == W:
                p[i, 2] = p[i - 1, 2]
        directed = sum(edge_energy_J(MODEL, p[i], m[i], p[i + 1], m[i + 1]) for i in range(n - 1))
        weights = edge_weights_J(MODEL, p[:-1], m[:-1], p[1:], m[1:])
        assert np.all(weights >= 0)
        assert directed == pytest.approx(weights.sum() + weight_offset_J(MODEL, p[0, 2], p[-1, 2], m[0], m[-1]), rel=1e-12, abs=1e-9)
        back = sum(edge_energy_J(MODEL, p[i + 1], m[i + 1], p[i], m[i]) for i in range(n - 1))
        assert weights.sum() == pytest.approx(0.5 * (directed + back), rel=1e-12)


@pytest.mark.parametrize("seed", range(4))
def test_heuristic_stays_admissible_with_the_calibrated_terms(seed):
    rng = np.random.default_rng(seed)
    n, n_walk = 250, 125
    walk = np.column_stack([rng.uniform(0, 10, (n_walk, 2)), rng.choice([0.0, 1.5], n_walk)])
    pos = np.vstack([walk, rng.uniform([0, 0, 0], [10, 10, 4], (n - n_walk, 3))])
    modes = np.array([W] * n_walk + [F] * (n - n_walk))
    pairs = cKDTree(pos).query_pairs(2.5, output_type="ndarray")
    pairs = pairs[~((modes[pairs[:, 0]] == W) & (modes[pairs[:, 1]] == W) & (pos[pairs[:, 0], 2] != pos[pairs[:, 1], 2]))]
    w = edge_weights_J(MODEL, pos[pairs[:, 0]], modes[pairs[:, 0]], pos[pairs[:, 1]], modes[pairs[:, 1]])
    graph = sp.coo_matrix((w, (pairs[:, 0], pairs[:, 1])), shape=(n, n)).tocsr()
    for goal in rng.choice(n, 5, replace=False):
        cost = dijkstra(graph, directed=False, indices=goal)
        ok = np.isfinite(cost)
        h = np.array([heuristic_J(MODEL, pos[i], modes[i], pos[goal], modes[goal]) for i in np.flatnonzero(ok)])
        assert np.all(h <= cost[ok] + 1e-9)


def test_a_short_last_flight_edge_lands_before_the_heading_has_turned():
    """The flight controller turns its heading at yaw_rate_radps: a hop that turns 90 degrees on a
    short last edge lands partly turned, and the walk after it turns the rest in place."""
    from mmplan.costs.energy import flight_polyline, profile_edges

    p = np.array([[0, 0, 0], [4, 0, 0.0], [4, 0.5, 0.0], [4, 3.0, 0.0]])
    m = np.array([W, F, W, W])
    edges, times = profile_edges(flight_polyline(p[:3], True, True, PROFILE), 1.0, 0.8, 0.25)
    turned = PROFILE.yaw_rate_radps * times[-1]  # only the last edge heads +y
    assert 0 < turned < math.pi / 2 - COSTS.turn_in_place_rad
    walk_after = segment_breakdowns(MODEL, p, m)[-1]
    assert walk_after.turn_J == pytest.approx(COSTS.turn_J_per_rad * (math.pi / 2 - turned), rel=1e-9)
    readme = readme_energy_J(COSTS, [(tuple(q), "walk" if k == W else "fly") for q, k in zip(p, m)])
    assert readme["turn_J"] == pytest.approx(walk_after.turn_J, rel=1e-6)
