"""Energy-model details the main tests leave open (written to kill costs/energy.py's mutants).

The default costs fly at 1 m/s, where P_f / v_f and P_f * v_f agree: here
every parameter differs, so each coefficient is pinned to its formula.
"""

import dataclasses
import math

import numpy as np
import pytest

from mmplan.config import CostConfig
from mmplan.costs.energy import EnergyBreakdown, EnergyModel, edge_energy_J, heuristic_J, min_transitions, path_energy, segment_breakdowns
from mmplan.modes import Mode

W, F = Mode.WALK.index, Mode.FLY.index
COSTS = CostConfig(mass_kg=3.0, gravity_mps2=9.5, walk_speed_mps=0.4, walk_power_W=50.0, flight_speed_mps=2.0, hover_power_W=600.0, transition_time_s=2.5, transition_power_W=30.0)
MODEL = EnergyModel.from_config(COSTS)


def test_every_coefficient_follows_its_formula_with_distinct_parameters():
    assert MODEL.walk_J_per_m == pytest.approx(50.0 / 0.4)
    assert MODEL.fly_J_per_m == pytest.approx(600.0 / 2.0)
    assert MODEL.weight_N == pytest.approx(3.0 * 9.5)
    assert MODEL.transition_J == pytest.approx(30.0 * 2.5)
    with pytest.raises(dataclasses.FrozenInstanceError):
        MODEL.walk_J_per_m = 1.0  # a model is a value: the planner and its tables share it


def test_to_dict_holds_the_parameters_the_derived_coefficients_and_the_formula():
    d = MODEL.to_dict()
    for key, value in COSTS.model_dump().items():
        assert d[key] == value
    assert d["walk_J_per_m"] == MODEL.walk_J_per_m and d["fly_J_per_m"] == MODEL.fly_J_per_m
    assert d["weight_N"] == MODEL.weight_N and d["transition_J"] == MODEL.transition_J
    for term in ("walk_power_W*length/walk_speed_mps", "hover_power_W*t_flight", "mass_kg*gravity_mps2*max(dz,0)", "transition_power_W*transition_time_s",
                 "walk_run_J", "turn_J_per_rad", "takeoff_J", "landing_J", "length/flight_speed_mps"):
        assert term in d["formula"]


def test_a_path_of_one_waypoint_costs_nothing():
    for p in (np.zeros((0, 3)), np.array([[1.0, 2.0, 0.0]])):
        e = path_energy(MODEL, p, np.full(len(p), W))
        assert e == EnergyBreakdown(0.0, 0.0, 0.0, 0.0, 0, 0.0, 0.0) and e.total_J == 0.0


def test_breakdown_terms_of_a_mixed_path_with_distinct_parameters():
    p = np.array([[0, 0, 0], [2, 0, 0], [2, 0, 3], [5, 4, 1], [5, 4, 1], [6, 4, 1]], float)
    m = np.array([W, W, F, F, W, W])
    e = path_energy(MODEL, p, m)
    assert e.walk_m == pytest.approx(2.0 + 1.0) and e.fly_m == pytest.approx(3.0 + np.sqrt(9 + 16 + 4) + 0.0)
    assert e.walk_J == pytest.approx(125.0 * 3.0) and e.fly_J == pytest.approx(300.0 * e.fly_m)
    assert e.climb_J == pytest.approx(28.5 * 3.0) and e.transition_J == pytest.approx(75.0 * 2) and e.transitions == 2
    assert e.total_J == pytest.approx(e.walk_J + e.fly_J + e.climb_J + e.transition_J)
    with pytest.raises(dataclasses.FrozenInstanceError):
        e.walk_J = 0.0  # a result record: PlanResult and the CLI share it
    assert e.to_dict() == dataclasses.asdict(e)
    assert set(e.to_dict()) == {"walk_J", "fly_J", "climb_J", "transition_J", "transitions", "walk_m", "fly_m", "turn_J", "walk_run_J", "fly_s"}
    assert e.turn_J == 0.0 and e.walk_run_J == 0.0 and e.fly_s == pytest.approx(e.fly_m / 2.0)  # the paper's model: no turns, cruise at v_f
    scalar = sum(edge_energy_J(MODEL, p[i], m[i], p[i + 1], m[i + 1]) for i in range(len(p) - 1))
    assert scalar == pytest.approx(e.total_J, rel=1e-12)


def test_edge_energy_terms_one_by_one():
    a, b = np.array([0.0, 0.0, 1.0]), np.array([3.0, 4.0, 1.0])
    assert edge_energy_J(MODEL, a, W, b, W) == pytest.approx(125.0 * 5.0)
    assert edge_energy_J(MODEL, a, F, b, F) == pytest.approx(300.0 * 5.0)
    assert edge_energy_J(MODEL, a, W, b, F) == pytest.approx(300.0 * 5.0 + 75.0)
    assert edge_energy_J(MODEL, b, F, a, W) == pytest.approx(300.0 * 5.0 + 75.0)
    up = np.array([0.0, 0.0, 3.0])
    assert edge_energy_J(MODEL, a, F, up, F) == pytest.approx(300.0 * 2.0 + 28.5 * 2.0)  # climbing pays m g dz
    assert edge_energy_J(MODEL, up, F, a, F) == pytest.approx(300.0 * 2.0)  # descending recovers nothing


def test_fewest_transitions_and_its_height_tolerance():
    assert min_transitions(W, 0.0, F, 0.0) == 1 and min_transitions(F, 2.0, W, 0.0) == 1
    assert min_transitions(W, 0.0, W, 1.0) == 2
    assert min_transitions(W, 0.0, W, 5e-7) == 0 and min_transitions(W, 0.0, W, 2e-6) == 2  # tol 1e-6 m
    assert min_transitions(F, 0.0, F, 3.0) == 0 and min_transitions(W, 1.0, W, 1.0) == 0


def test_heuristic_when_walking_costs_as_much_as_flying():
    same = EnergyModel.from_config(CostConfig(walk_power_W=650.0 * 0.3, hover_power_W=650.0, flight_speed_mps=1.0, walk_speed_mps=0.3))
    assert same.walk_J_per_m == pytest.approx(same.fly_J_per_m)
    a, g = np.array([0.0, 0.0, 0.0]), np.array([3.0, 0.0, 4.0])
    assert heuristic_J(same, a, F, g, F) == pytest.approx(same.fly_J_per_m * 5.0 + 0.5 * same.weight_N * 4.0, rel=1e-9)
    # and with walking barely cheaper, the split formula meets the diagonal continuously
    near = EnergyModel.from_config(CostConfig(walk_power_W=650.0 * 0.3 * 0.999, hover_power_W=650.0, flight_speed_mps=1.0, walk_speed_mps=0.3))
    assert heuristic_J(near, a, F, g, F) == pytest.approx(heuristic_J(same, a, F, g, F), rel=2e-3)
    assert heuristic_J(near, a, F, g, F) <= heuristic_J(same, a, F, g, F)


def test_edge_walks_takes_an_array_with_a_scalar_elementwise():
    from mmplan.costs.energy import edge_walks

    walk, fly = Mode.WALK.index, Mode.FLY.index
    assert edge_walks(np.array([walk, fly, walk]), walk).tolist() == [True, False, True]
    assert edge_walks(fly, np.array([walk, walk])).tolist() == [False, False]
    assert edge_walks(walk, walk) is True and edge_walks(walk, fly) is False


@pytest.mark.parametrize("speed, accel", [(2.5, 0.8), (0.6, 1.7)])
@pytest.mark.parametrize("points", [
    [[0, 0, 0], [0, 0, 0.3], [7, 0, 0.3]],
    [[0, 0, 0], [0, 0, 0.3], [2, 0, 0.3], [2, 1.5, 1.0], [0.5, 2, 1.2], [4, 4, 0.3]],
    [[0, 0, 0], [0.2, 0, 0.1]],
])
def test_flight_time_away_from_unit_speed_is_the_speed_envelopes_integral(points, speed, accel):
    """At 1 m/s v and 1/v and v² coincide: away from it each edge's time is the README's integral."""
    from mmplan.costs.energy import profile_edges
    from tests.energy_formula import envelope_edge_times_s

    _, times = profile_edges(np.array(points, float), speed, accel, 0.25)
    _, reference = envelope_edge_times_s([tuple(p) for p in points], speed, accel, 0.25)
    assert times == pytest.approx(reference, rel=1e-7)


def test_a_long_straight_flight_takes_length_over_speed_plus_speed_over_accel():
    from mmplan.costs.energy import profile_time_s

    for speed, accel, length in ((2.5, 0.8, 30.0), (0.6, 1.7, 4.0)):
        assert profile_time_s(np.array([[0, 0, 0], [length, 0, 0.0]]), speed, accel, 0.25) == pytest.approx(length / speed + speed / accel, rel=1e-12)
    # too short to reach the speed: a triangle, 2 sqrt(d / a)
    assert profile_time_s(np.array([[0, 0, 0], [1.0, 0, 0.0]]), 2.5, 0.8, 0.25) == pytest.approx(2.0 * np.sqrt(1.0 / 0.8), rel=1e-12)


def test_a_straight_or_reversing_flight_through_a_waypoint_survives_round_off():
    """cos of the turn at (0.3, 0.9, 2.1) rounds to 1 + 2e-16 (straight on) and -1 - 2e-16 (straight back)."""
    from mmplan.costs.energy import profile_time_s
    from tests.energy_formula import envelope_time_s

    d = np.array([0.3, 0.9, 2.1])
    straight = np.array([np.zeros(3), d, 2 * d])
    assert profile_time_s(straight, 2.5, 0.8, 0.25) == pytest.approx(profile_time_s(straight[[0, 2]], 2.5, 0.8, 0.25), rel=1e-12)
    back = np.array([np.zeros(3), d, np.zeros(3)])
    assert profile_time_s(back, 2.5, 0.8, 0.25) == pytest.approx(envelope_time_s([tuple(p) for p in back], 2.5, 0.8, 0.25), rel=1e-7)


def _polylines(seed, n=12):
    """Random polylines whose edges alternate long and short (a short edge after a fast vertex makes
    the backward, deceleration pass bind; after a slow one, the forward pass)."""
    rng = np.random.default_rng(seed)
    for _ in range(n):
        k = int(rng.integers(3, 7))
        steps = rng.normal(size=(k, 3)) * np.where(rng.uniform(size=(k, 1)) < 0.5, 0.15, 4.0)
        yield np.vstack([np.zeros(3), np.cumsum(steps, axis=0)])


@pytest.mark.parametrize("seed", range(3))
def test_flight_time_of_polylines_with_short_edges_is_the_speed_envelopes_integral(seed):
    from mmplan.costs.energy import profile_edges
    from tests.energy_formula import envelope_edge_times_s

    for pts in _polylines(seed):
        _, times = profile_edges(pts, 2.5, 0.8, 0.25)
        _, reference = envelope_edge_times_s([tuple(p) for p in pts], 2.5, 0.8, 0.25)
        assert times == pytest.approx(reference, rel=1e-7)


def test_a_flight_is_priced_along_the_flight_controllers_own_path():
    """Take-off straight up from the start, the fly waypoints, an approach above the landing point
    (sim.control_fly.fly_path_points, the COM path the controller follows), away from x = y."""
    from mmplan.config import FlightProfileConfig
    from mmplan.costs.energy import flight_time_s
    from mmplan.sim.control_fly import fly_path_points
    from tests.energy_formula import envelope_time_s

    prof = FlightProfileConfig(accel_mps2=0.9, takeoff_height_m=0.4, approach_height_m=0.4, corner_min_frac=0.3)
    costs = CostConfig(flight_speed_mps=1.7, flight_profile=prof)
    pts = np.array([[3.0, 1.0, 0.0], [5.0, 2.5, 1.5], [9.0, 4.0, 1.0], [11.0, 7.0, 0.5]])
    path = fly_path_points(pts[0], pts[1:], 0.0, 0.4, 0.4)
    assert flight_time_s(costs, pts, True, True) == pytest.approx(envelope_time_s([tuple(p) for p in path], 1.7, 0.9, 0.3), rel=1e-7)


def test_without_a_flight_profile_a_flight_takes_its_length_over_the_flight_speed():
    from mmplan.costs.energy import flight_time_s

    pts = np.array([[0.0, 0.0, 0.0], [3.0, 4.0, 0.0], [3.0, 4.0, 2.0], [0.0, 0.0, 2.0]])
    for takes_off, lands in ((True, True), (False, False)):
        assert flight_time_s(COSTS, pts, takes_off, lands) == pytest.approx((5.0 + 2.0 + 5.0) / 2.0, rel=1e-12)
    assert flight_time_s(COSTS, pts.tolist(), True, False) == pytest.approx(6.0, rel=1e-12)


def test_take_off_and_landing_edges_carry_the_overheads_of_a_long_level_flight():
    """T = C_t + takeoff_J + P_f Δt_to and L = C_t + landing_J + P_f Δt_land, the overheads taken on a
    100 m level flight (README): its time with a vertical take-off from its start (or an approach above its
    landing point) minus cruising it, minus the v / (2 a) an end in the air ramps in."""
    from mmplan.config import FlightProfileConfig
    from tests.energy_formula import envelope_time_s

    v, a, up, approach = 2.5, 0.8, 0.3, 0.5
    prof = FlightProfileConfig(accel_mps2=a, takeoff_height_m=up, approach_height_m=approach, corner_min_frac=0.25)
    costs = CostConfig(flight_speed_mps=v, hover_power_W=700.0, transition_time_s=2.0, transition_power_W=15.0, takeoff_J=40.0, landing_J=90.0, flight_profile=prof)
    model = EnergyModel.from_config(costs)
    air_end_s = v / (2 * a)
    assert envelope_time_s([(0, 0, 0), (100, 0, 0)], v, a, 0.25) - 100 / v == pytest.approx(2 * air_end_s, rel=1e-9)
    takeoff_s = envelope_time_s([(0, 0, 0), (0, 0, up), (100, 0, 0)], v, a, 0.25) - 100 / v - air_end_s
    landing_s = envelope_time_s([(0, 0, 0), (100, 0, approach)], v, a, 0.25) - 100 / v - air_end_s
    assert takeoff_s > 0.3 and landing_s > 0.0
    assert model.takeoff_edge_J == pytest.approx(30.0 + 40.0 + 700.0 * takeoff_s, rel=1e-9)
    assert model.landing_edge_J == pytest.approx(30.0 + 90.0 + 700.0 * landing_s, rel=1e-9)
    plain = EnergyModel.from_config(costs.model_copy(update={"flight_profile": None}))  # the paper: no overheads
    assert (plain.takeoff_edge_J, plain.landing_edge_J) == pytest.approx((70.0, 120.0), rel=1e-12)


def test_a_path_that_goes_nowhere_reports_zero_of_every_term():
    for p in (np.zeros((0, 3)), np.array([[1.0, 2.0, 0.0]])):
        e = path_energy(MODEL, p, np.full(len(p), W)).to_dict()
        assert e == {k: 0 for k in ("walk_J", "fly_J", "climb_J", "transition_J", "transitions", "walk_m", "fly_m", "turn_J", "walk_run_J", "fly_s")}


def test_roadmap_weights_price_walking_per_surface_like_the_path():
    """The ground and a patch where walking takes 2.5 times as long: A*'s symmetric weight of a walk
    edge is what the path pays for it, c_w times the walked length at each surface's factor."""
    from mmplan.costs.energy import edge_weights_J
    from mmplan.world import FrictionRegion

    regions = (FrictionRegion("ground", 0.0, (0.0, 0.0), (20.0, 20.0), 0.6, 0.5), FrictionRegion("wet", 0.0, (4.0, 0.0), (6.0, 20.0), 0.3, 0.25, True, 2.5))
    model = dataclasses.replace(MODEL, walk_regions=regions)
    a = np.array([[1.0, 5.0, 0.0], [5.0, 2.0, 0.0], [7.0, 1.0, 0.0]])
    b = np.array([[9.0, 5.0, 0.0], [5.0, 9.0, 0.0], [8.0, 3.0, 0.0]])
    want = [125.0 * (6.0 + 2.0 * 2.5), 125.0 * 7.0 * 2.5, 125.0 * np.hypot(1.0, 2.0)]
    assert edge_weights_J(model, a, np.full(3, W), b, np.full(3, W)).tolist() == pytest.approx(want, rel=1e-12)
    for p, q, w in zip(a, b, want):
        assert path_energy(model, np.array([p, q]), np.array([W, W])).walk_J == pytest.approx(w, rel=1e-12)


def _readme_total(costs, p, m):
    from tests.energy_formula import readme_energy_J

    return readme_energy_J(costs, [(tuple(q), "walk" if k == W else "fly") for q, k in zip(p, m)])


def test_turns_across_the_heading_cut_at_180_degrees_are_the_short_way_round():
    from mmplan.config import FlightProfileConfig

    prof = FlightProfileConfig(accel_mps2=0.8, takeoff_height_m=0.3, approach_height_m=0.3, corner_min_frac=0.25, yaw_rate_radps=0.2)
    costs = CostConfig(turn_J_per_rad=40.0, turn_in_place_rad=0.3, walk_run_J=5.0, flight_profile=prof)
    model = EnergyModel.from_config(costs)
    h1, h2 = math.radians(170.0), math.radians(-160.0)  # 30 degrees apart across the cut
    walk = np.array([[0, 0, 0], [2 * math.cos(h1), 2 * math.sin(h1), 0], [2 * math.cos(h1) + 2 * math.cos(h2), 2 * math.sin(h1) + 2 * math.sin(h2), 0]])
    assert path_energy(model, walk, np.full(3, W)).turn_J == pytest.approx(40.0 * math.radians(30.0), rel=1e-9)
    # a flight heading 170 degrees whose last edge heads -160 degrees: the heading turns 30 degrees
    # (at most 0.2 rad/s) the short way, and the walk after the landing turns the rest from there
    fly = np.array([walk[0], walk[1] + [0, 0, 1.0], walk[2] + [0, 0, 1.0], walk[2] + [0, 0, 1.0], walk[2] + [0, 4.0, 1.0]])
    m = np.array([W, F, F, W, W])
    e = path_energy(model, fly, m)
    want = _readme_total(costs, fly, m)
    assert e.turn_J == pytest.approx(want["turn_J"], rel=1e-6) and e.turn_J > 0
    assert e.total_J == pytest.approx(want["total_J"], rel=1e-7)


def test_a_turn_priced_at_one_joule_per_radian_is_priced():
    costs = CostConfig(turn_J_per_rad=1.0, turn_in_place_rad=0.1)
    square = path_energy(EnergyModel.from_config(costs), np.array([[0, 0, 0], [2, 0, 0], [2, 2, 0.0]]), np.full(3, W))
    assert square.turn_J == pytest.approx(math.pi / 2)


def test_steep_flight_edges_do_not_turn_the_heading_the_robot_lands_with():
    """Only an edge at least 30 % horizontal turns the flight's heading: a steep last edge (0.6 m
    across, 2.3 m up) leaves the heading the long edge before it set (+x), so the walk on +x does not turn."""
    from mmplan.config import FlightProfileConfig

    prof = FlightProfileConfig(accel_mps2=0.8, takeoff_height_m=0.3, approach_height_m=0.3, corner_min_frac=0.25)
    costs = CostConfig(turn_J_per_rad=40.0, turn_in_place_rad=0.3, flight_profile=prof)
    model = EnergyModel.from_config(costs)
    p = np.array([[0, 0, 0], [4, 0, 1.0], [4, 0.6, 3.0], [8, 0.6, 3.0]])
    m = np.array([W, F, W, W])
    assert segment_breakdowns(model, p, m)[-1].turn_J == 0.0
    assert path_energy(model, p, m).total_J == pytest.approx(_readme_total(costs, p, m)["total_J"], rel=1e-7)
    # the same landing 2 m across (a mostly horizontal edge, heading about +y) turns the walk
    q = np.array([[0, 0, 0], [4, 0, 1.0], [4, 4.0, 1.5], [8, 4.0, 1.5]])
    assert segment_breakdowns(model, q, m)[-1].turn_J > 0
    assert path_energy(model, q, m).total_J == pytest.approx(_readme_total(costs, q, m)["total_J"], rel=1e-7)


def test_a_path_priced_from_a_segment_start_with_its_arrival_heading_is_the_rest_of_the_whole():
    """Refinement prices a window of the path from the heading the robot arrives with there
    (``segment_headings``): the tail's energy from each segment start is the whole minus the segments before."""
    from mmplan.config import FlightProfileConfig
    from mmplan.costs.energy import runs_of, segment_headings

    prof = FlightProfileConfig(accel_mps2=0.8, takeoff_height_m=0.3, approach_height_m=0.3, corner_min_frac=0.25)
    model = EnergyModel.from_config(CostConfig(turn_J_per_rad=40.0, turn_in_place_rad=0.3, walk_run_J=5.0, flight_profile=prof))
    p = np.array([[0, 0, 0], [2, 0, 0], [2, 2, 0], [3, 2, 1.5], [5, 3, 2.0], [6, 4, 1.0], [6, 1, 1.0], [8, 1, 1.0]], float)
    m = np.array([W, W, W, F, F, W, W, W])
    parts = segment_breakdowns(model, p, m)
    headings = segment_headings(model, p, m)
    starts = [i for _, i, _ in runs_of([a == W and b == W for a, b in zip(m[:-1], m[1:])])]
    assert len(parts) == len(headings) == len(starts) == 3 and headings[0] is None
    for s, i in enumerate(starts):
        tail = path_energy(model, p[i:], m[i:], headings[s]).total_J
        assert tail == pytest.approx(sum(b.total_J for b in parts[s:]), rel=1e-12)
    assert path_energy(model, p[5:], m[5:]).turn_J < parts[2].turn_J  # without the arrival heading the landing turn is lost
    # a straight walk entered at right angles turns a quarter turn first
    assert path_energy(model, p[:2], m[:2], math.pi / 2).turn_J == pytest.approx(40.0 * math.pi / 2)


def test_every_walk_that_moves_pays_its_start_and_stop_and_standing_still_pays_nothing():
    model = EnergyModel.from_config(CostConfig(walk_run_J=24.0))
    short = path_energy(model, np.array([[0, 0, 0], [0.3, 0.4, 0.0]]), np.array([W, W]))
    assert short.walk_run_J == 24.0 and short.walk_m == pytest.approx(0.5)
    still = path_energy(model, np.array([[1, 1, 0], [1, 1, 0.0]]), np.array([W, W]))
    assert still.walk_run_J == 0.0 and still.total_J == 0.0
    two = path_energy(model, np.array([[0, 0, 0], [0.5, 0, 0], [0.5, 0, 2.0], [1.0, 0, 2.0], [1.2, 0, 2.0]]), np.array([W, W, F, W, W]))
    assert two.walk_run_J == 48.0  # one start and stop per walk segment


def test_a_walk_of_several_edges_pays_each_at_its_surface():
    from mmplan.world import FrictionRegion

    regions = (FrictionRegion("ground", 0.0, (0.0, 0.0), (20.0, 20.0), 0.6, 0.5), FrictionRegion("wet", 0.0, (4.0, 0.0), (6.0, 20.0), 0.3, 0.25, True, 2.5))
    model = dataclasses.replace(MODEL, walk_regions=regions)
    p = np.array([[1.0, 5.0, 0.0], [5.0, 5.0, 0.0], [5.0, 8.0, 0.0], [9.0, 8.0, 0.0]])
    e = path_energy(model, p, np.full(4, W))
    assert e.walk_J == pytest.approx(125.0 * (3.0 + 1.0 * 2.5 + 3.0 * 2.5 + 1.0 * 2.5 + 3.0)) and e.walk_m == pytest.approx(11.0)


def _random_paths(seed, n_paths):
    """Mixed walk / fly waypoint sequences (walking keeps its height), starting and ending in either mode."""
    rng = np.random.default_rng(seed)
    for _ in range(n_paths):
        n = int(rng.integers(2, 9))
        p = np.column_stack([rng.uniform(0, 6, (n, 2)), rng.choice([0.0, 1.0, 2.5], n)])
        m = rng.integers(0, 2, n)
        for i in range(1, n):
            if m[i] == W and m[i - 1] == W:
                p[i, 2] = p[i - 1, 2]
            if rng.uniform() < 0.15:  # a vertical edge (no heading) or a steep one
                p[i, :2] = p[i - 1, :2] + (0.0 if rng.uniform() < 0.5 else rng.uniform(-0.3, 0.3, 2))
        yield p, m


@pytest.mark.filterwarnings("ignore::scipy.integrate.IntegrationWarning")  # the reference's quadrature, at a corner
@pytest.mark.parametrize("profiled", [False, True])
def test_path_energy_of_random_mixed_paths_is_the_readme_formula(profiled):
    """Headings carried through flights (from the walk before, or the first edge of a path that starts
    in the air; the last horizontal edge, or the yaw-rate-limited reference), touch-and-go landings,
    vertical and steep edges: term by term against the README's formula."""
    from mmplan.config import FlightProfileConfig

    prof = FlightProfileConfig(accel_mps2=0.8, takeoff_height_m=0.3, approach_height_m=0.4, corner_min_frac=0.25, yaw_rate_radps=0.15) if profiled else None
    costs = CostConfig(turn_J_per_rad=40.0, turn_in_place_rad=0.3, walk_run_J=5.0, takeoff_J=20.0, landing_J=70.0, climb_J_per_m=9.0, flight_profile=prof)
    model = EnergyModel.from_config(costs)
    for p, m in _random_paths(3 if profiled else 4, 150):
        e, want = path_energy(model, p, m), _readme_total(costs, p, m)
        for term in ("walk_J", "fly_J", "climb_J", "transition_J", "turn_J", "walk_run_J", "total_J"):
            assert getattr(e, term) == pytest.approx(want[term], rel=1e-6, abs=1e-6), (term, p.tolist(), m.tolist())
        assert e.transitions == int(np.count_nonzero(m[1:] != m[:-1]))


@pytest.mark.parametrize("profiled", [False, True])
def test_one_path_pricer_prices_many_related_paths_as_path_energy_does(profiled):
    """Refinement prices thousands of paths that differ in a waypoint or two with one ``PathPricer``,
    which remembers each walk edge, flight and mode sequence it has priced: every later price and
    arrival heading must still be the plain function's, bit for bit, with or without a heading in."""
    from mmplan.config import FlightProfileConfig
    from mmplan.costs.energy import PathPricer, segment_headings

    prof = FlightProfileConfig(accel_mps2=0.8, takeoff_height_m=0.3, approach_height_m=0.4, corner_min_frac=0.25, yaw_rate_radps=0.15) if profiled else None
    costs = CostConfig(turn_J_per_rad=40.0, turn_in_place_rad=0.3, walk_run_J=5.0, takeoff_J=20.0, landing_J=70.0, climb_J_per_m=9.0, flight_profile=prof)
    model = EnergyModel.from_config(costs)
    pricer = PathPricer(model)
    rng = np.random.default_rng(11)
    priced = 0
    for p, m in _random_paths(5, 60):
        # the path, then trials moving one waypoint (its edges and flight change, the rest is remembered)
        for trial in range(4):
            q = p.copy()
            if trial:
                k = int(rng.integers(0, len(q)))
                q[k, :2] += rng.uniform(-0.5, 0.5, 2)
            for heading_in in (None, float(rng.uniform(-math.pi, math.pi))):
                got = pricer.total_J(q.tolist(), m.tolist(), heading_in)
                assert got == path_energy(model, q, m, heading_in).total_J, (q.tolist(), m.tolist(), heading_in)
            assert pricer.segment_headings(q, m) == segment_headings(model, q, m)
            priced += 1
    assert priced == 240  # each path is priced twice (both headings in): the second reads the memos
    # and against the README's formula for the first few
    for p, m in list(_random_paths(5, 60))[:5]:
        assert pricer.total_J(p.tolist(), m.tolist()) == pytest.approx(_readme_total(costs, p, m)["total_J"], rel=1e-6, abs=1e-6)


@pytest.mark.parametrize("which", ["defaults", "walk_as_dear_as_flight", "friction_regions"])
def test_heuristics_of_many_states_are_the_scalar_heuristic_bit_for_bit(which):
    """The roadmap objective prices every state to the goal at once: each entry must be the float
    ``heuristic_J`` gives for that state alone (A*'s order of expansion depends on it)."""
    import dataclasses
    import math

    from mmplan.costs.energy import heuristics_J
    from mmplan.world import FrictionRegion

    model = EnergyModel.from_config(CostConfig())
    if which == "walk_as_dear_as_flight":
        model = EnergyModel.from_config(CostConfig(walk_power_W=650.0 * 0.3, hover_power_W=650.0, flight_speed_mps=1.0, walk_speed_mps=0.3))
    elif which == "friction_regions":  # the cheapest walkable region sets the walking price; ice does not count
        regions = (FrictionRegion("wet", 0.0, (0.0, 0.0), (5.0, 5.0), 0.5, 0.4, True, 1.3), FrictionRegion("ice", 0.0, (5.0, 0.0), (9.0, 5.0), 0.5, 0.4, False, math.inf))
        model = dataclasses.replace(model, walk_regions=regions)
    rng = np.random.default_rng(3)
    p = rng.uniform(-20.0, 20.0, (400, 3))
    p[::3, 2] = 0.0  # many at the goal's height, some within the transitions' 1e-6 m tolerance of it
    p[1::7, 2] = 1e-7
    p[2::11, 2] = 1e-6  # exactly the tolerance from a goal at z = 0: no walk at another height
    p[3::13, 2] = 1.5e-6  # just beyond it: two transitions
    modes = rng.integers(0, 2, 400)
    for goal, goal_mode in (((1.0, -2.0, 0.0), W), ((3.0, 4.0, 2.5), F), (tuple(p[5]), int(modes[5]))):
        got = heuristics_J(model, p, modes, goal, goal_mode)
        want = [heuristic_J(model, p[k], int(modes[k]), goal, goal_mode) for k in range(len(p))]
        assert [x.hex() for x in got.tolist()] == [x.hex() for x in want]
