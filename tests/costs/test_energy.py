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
