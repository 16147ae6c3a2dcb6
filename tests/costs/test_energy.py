import math

import numpy as np
import pytest
import scipy.sparse as sp
from scipy.sparse.csgraph import dijkstra
from scipy.spatial import cKDTree

from mmplan.config import CostConfig
from mmplan.costs.energy import EnergyModel, edge_energy_J, edge_weights_J, heuristic_J, path_energy, weight_offset_J
from mmplan.modes import Mode

W, F = Mode.WALK.index, Mode.FLY.index
MODEL = EnergyModel.from_config(CostConfig())


def test_coefficients_follow_the_paper_formulas():
    c = CostConfig()
    assert MODEL.walk_J_per_m == c.walk_power_W / c.walk_speed_mps
    assert MODEL.fly_J_per_m == c.hover_power_W / c.flight_speed_mps
    assert MODEL.weight_N == c.mass_kg * c.gravity_mps2
    assert MODEL.transition_J == c.transition_power_W * c.transition_time_s


def test_edge_weight_equals_its_energy_breakdown_in_both_directions():
    rng = np.random.default_rng(0)
    for _ in range(300):
        a, b = rng.uniform(0, 5, 3), rng.uniform(0, 5, 3)
        ma, mb = rng.integers(0, 2, 2)
        if ma == W and mb == W:
            b[2] = a[2]
        w = edge_weights_J(MODEL, a, [ma], b, [mb])[0]
        fwd = path_energy(MODEL, np.array([a, b]), np.array([ma, mb]))
        back = path_energy(MODEL, np.array([b, a]), np.array([mb, ma]))
        # the stored weight is the mean of the two directed energies, each a sum of its terms
        assert w == pytest.approx(0.5 * (fwd.total_J + back.total_J), rel=1e-12)
        assert fwd.total_J == pytest.approx(w + weight_offset_J(MODEL, a[2], b[2]), rel=1e-12, abs=1e-9)
        assert fwd.total_J >= 0 and back.total_J >= 0
        d = float(np.linalg.norm(b - a))
        if ma == W and mb == W:
            assert fwd.walk_J == pytest.approx(MODEL.walk_J_per_m * d) and fwd.fly_J == 0
        else:
            assert fwd.fly_J == pytest.approx(MODEL.fly_J_per_m * d)
            assert fwd.climb_J == pytest.approx(MODEL.weight_N * max(b[2] - a[2], 0.0))
        assert fwd.transitions == int(ma != mb)
        assert edge_energy_J(MODEL, a, ma, b, mb) == pytest.approx(fwd.total_J, rel=1e-12, abs=1e-12)
        assert edge_energy_J(MODEL, b, mb, a, ma) == pytest.approx(back.total_J, rel=1e-12, abs=1e-12)


def test_path_energy_is_sum_of_weights_plus_offset():
    p = np.array([[0, 0, 0], [3, 0, 0], [4, 0, 2], [6, 1, 3], [7, 1, 1], [8, 1, 1], [10, 1, 1]], float)
    m = np.array([W, W, F, F, F, W, W])
    e = path_energy(MODEL, p, m)
    w = edge_weights_J(MODEL, p[:-1], m[:-1], p[1:], m[1:]).sum()
    assert e.total_J == pytest.approx(w + weight_offset_J(MODEL, 0.0, 1.0))
    assert e.transitions == 2
    assert e.climb_J == pytest.approx(MODEL.weight_N * 3.0)  # climbs 2 + 1, the 2 m descent recovers nothing
    assert e.walk_m == pytest.approx(3.0 + 2.0)


def _random_roadmap(rng, n=250):
    """Walk nodes on two levels and fly nodes in between, connected within R as the planner does."""
    n_walk = n // 2
    walk = np.column_stack([rng.uniform(0, 10, (n_walk, 2)), rng.choice([0.0, 1.5], n_walk)])
    fly = rng.uniform([0, 0, 0], [10, 10, 4], (n - n_walk, 3))
    pos = np.vstack([walk, fly])
    modes = np.array([W] * n_walk + [F] * (n - n_walk))
    pairs = cKDTree(pos).query_pairs(2.5, output_type="ndarray")
    keep = ~((modes[pairs[:, 0]] == W) & (modes[pairs[:, 1]] == W) & (pos[pairs[:, 0], 2] != pos[pairs[:, 1], 2]))
    pairs = pairs[keep]
    w = edge_weights_J(MODEL, pos[pairs[:, 0]], modes[pairs[:, 0]], pos[pairs[:, 1]], modes[pairs[:, 1]])
    graph = sp.coo_matrix((w, (pairs[:, 0], pairs[:, 1])), shape=(n, n)).tocsr()
    return pos, modes, graph


@pytest.mark.parametrize("seed", range(5))
@pytest.mark.parametrize("costs", [CostConfig(), CostConfig(walk_power_W=400.0), CostConfig(hover_power_W=30.0, transition_power_W=0.0)])
def test_heuristic_is_admissible_against_exact_costs_to_go(seed, costs):
    model = EnergyModel.from_config(costs)
    rng = np.random.default_rng(seed)
    pos, modes, graph = _random_roadmap(rng)
    pos_graph = graph.copy()
    pos_graph.data = edge_weights_J(model, pos[graph.tocoo().row], modes[graph.tocoo().row], pos[graph.tocoo().col], modes[graph.tocoo().col])
    for goal in rng.choice(len(pos), 5, replace=False):
        cost_to_go = dijkstra(pos_graph, directed=False, indices=goal)
        reachable = np.isfinite(cost_to_go)
        h = np.array([heuristic_J(model, pos[i], modes[i], pos[goal], modes[goal]) for i in np.flatnonzero(reachable)])
        assert np.all(h <= cost_to_go[reachable] + 1e-9)
        assert heuristic_J(model, pos[goal], modes[goal], pos[goal], modes[goal]) == 0.0


def test_heuristic_stays_below_a_diagonal_flight_where_the_papers_split_does_not():
    """With walking at 400 J/m against flying at 650 J/m, walking 3 m then climbing 3 m (the paper's
    estimate) costs more than flying the 45° diagonal; the heuristic must not exceed the diagonal."""
    model = EnergyModel.from_config(CostConfig(walk_power_W=120.0))
    a, g = np.array([0, 0, 0.0]), np.array([3, 0, 3.0])
    diagonal = model.fly_J_per_m * math.hypot(3, 3) + 0.5 * model.weight_N * 3
    paper = model.walk_J_per_m * 3 + model.fly_J_per_m * 3 + 0.5 * model.weight_N * 3
    ours = heuristic_J(model, a, F, g, F)
    assert paper > diagonal
    assert ours <= diagonal + 1e-9
    assert ours > 0.9 * diagonal  # and it is not trivially loose


# Tightness: the heuristic against closed-form values in hand cases (admissibility alone
# would accept a heuristic that dropped a term).  Default costs: c_w = 200 J/m, c_f = 650 J/m,
# m g = 43.164 N, C_t = 120 J.
CW, CF, MG, CT = 60.0 / 0.3, 650.0, 4.4 * 9.81, 40.0 * 3.0
CLIMB_PER_M = math.sqrt(CF**2 - CW**2)  # min over h of c_w (H - h) + c_f sqrt(h^2 + V^2) = c_w H + V sqrt(c_f^2 - c_w^2)


def test_heuristic_closed_form_walk_to_fly_adds_one_transformation():
    assert MODEL.walk_J_per_m == pytest.approx(CW) and MODEL.transition_J == pytest.approx(CT)
    a = np.array([1.0, 2.0, 0.0])
    assert heuristic_J(MODEL, a, W, a, F) == pytest.approx(CT, rel=1e-12)  # transform where it stands: the edge's own weight
    assert heuristic_J(MODEL, a, W, a, F) == pytest.approx(edge_weights_J(MODEL, a, [W], a, [F])[0], rel=1e-12)
    g = a + [3.0, 4.0, 0.0]
    assert heuristic_J(MODEL, a, W, g, F) == pytest.approx(CW * 5.0 + CT, rel=1e-12)
    assert heuristic_J(MODEL, g, F, a, W) == pytest.approx(CW * 5.0 + CT, rel=1e-12)
    assert heuristic_J(MODEL, a, W, g, F) - heuristic_J(MODEL, a, F, g, F) == pytest.approx(CT, rel=1e-12)
    up = a + [3.0, 4.0, 2.0]
    assert heuristic_J(MODEL, a, W, up, F) == pytest.approx(CW * 5.0 + 2.0 * CLIMB_PER_M + 0.5 * MG * 2.0 + CT, rel=1e-12)


def test_heuristic_closed_form_walk_between_levels_adds_two_transformations_and_the_climb():
    z0, z1 = 0.0, 1.5
    low, high = np.array([0.0, 0.0, z0]), np.array([6.0, 8.0, z1])
    expected = CW * 10.0 + (z1 - z0) * CLIMB_PER_M + 0.5 * MG * (z1 - z0) + 2 * CT
    assert heuristic_J(MODEL, low, W, high, W) == pytest.approx(expected, rel=1e-12)
    assert heuristic_J(MODEL, high, W, low, W) == pytest.approx(expected, rel=1e-12)  # the weights are symmetric
    assert heuristic_J(MODEL, low, W, high, W) - heuristic_J(MODEL, low, F, high, F) == pytest.approx(2 * CT, rel=1e-12)
    above = np.array([0.0, 0.0, z1])  # straight up: no horizontal distance to walk
    assert heuristic_J(MODEL, low, W, above, W) == pytest.approx(CF * z1 + 0.5 * MG * z1 + 2 * CT, rel=1e-12)
    level = np.array([6.0, 8.0, z0])  # same level: one walk, no transformation, exactly the edge's weight
    assert heuristic_J(MODEL, low, W, level, W) == pytest.approx(CW * 10.0, rel=1e-12)
    assert heuristic_J(MODEL, low, W, level, W) == pytest.approx(edge_weights_J(MODEL, low, [W], level, [W])[0], rel=1e-12)


def test_heuristic_closed_form_pure_flight_diagonally():
    a, g = np.array([0.0, 0.0, 1.0]), np.array([3.0, 0.0, 5.0])  # H = 3, V = 4
    h_fly = 4.0 * CW / CLIMB_PER_M
    assert 0 < h_fly < 3.0  # the optimal split flies part of the horizontal distance
    expected = CW * 3.0 + 4.0 * CLIMB_PER_M + 0.5 * MG * 4.0
    assert heuristic_J(MODEL, a, F, g, F) == pytest.approx(expected, rel=1e-12)
    assert heuristic_J(MODEL, a, F, g, F) == pytest.approx(CW * (3.0 - h_fly) + CF * math.hypot(h_fly, 4.0) + 0.5 * MG * 4.0, rel=1e-12)
    assert heuristic_J(MODEL, g, F, a, F) == pytest.approx(expected, rel=1e-12)
    # walking dearer than flying: the bound is the straight diagonal flight, i.e. that edge's weight
    dear_walk = EnergyModel.from_config(CostConfig(walk_power_W=400.0))
    diagonal = CF * 5.0 + 0.5 * MG * 4.0
    assert heuristic_J(dear_walk, a, F, g, F) == pytest.approx(diagonal, rel=1e-12)
    assert heuristic_J(dear_walk, a, F, g, F) == pytest.approx(edge_weights_J(dear_walk, a, [F], g, [F])[0], rel=1e-12)
