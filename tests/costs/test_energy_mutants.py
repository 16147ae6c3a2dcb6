"""Energy-model details the main tests leave open (written to kill costs/energy.py's mutants).

The default costs fly at 1 m/s, where P_f / v_f and P_f * v_f agree: here
every parameter differs, so each coefficient is pinned to its formula.
"""

import dataclasses

import numpy as np
import pytest

from mmplan.config import CostConfig
from mmplan.costs.energy import EnergyBreakdown, EnergyModel, edge_energy_J, heuristic_J, min_transitions, path_energy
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
