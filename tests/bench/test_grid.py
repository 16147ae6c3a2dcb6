import math

import numpy as np
import pytest
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from mmplan.bench.grid import grid_nodes, grid_radius_m
from mmplan.bench.table1 import run_grid
from mmplan.config import experiment_from_dict
from mmplan.costs.energy import EnergyModel, edge_energy_J, edge_weights_J, weight_offset_J
from mmplan.modes import Mode
from mmplan.planner import MultiModalPlanner
from mmplan.statespaces.robot import RobotShape
from mmplan.statespaces.validity import edge_rejection, state_rejection
from mmplan.world import World
from tests.energy_formula import readme_energy_J, result_waypoints


def _world(exp):
    return World.from_experiment(exp), RobotShape.from_config(exp.robot)


def test_grid_nodes_valid_on_lattice_and_on_their_surfaces(small_experiment):
    world, shape = _world(small_experiment)
    nodes = grid_nodes(world, shape, 0.25)
    assert nodes.count(Mode.WALK) > 100 and nodes.count(Mode.FLY) > 1000
    p = nodes.positions_m
    assert np.allclose(p / 0.25, np.round(p / 0.25))
    assert len({tuple(q) for q in p}) == len(p)  # no two nodes share a point
    for q, m, sid in zip(p, nodes.modes, nodes.surface_ids):
        mode = Mode.from_index(m)
        assert state_rejection(world, shape, q, mode) is None
        if mode is Mode.WALK:
            assert world.surface_under(q, shape.walk.turn_radius_m).surface_id == sid
        else:
            assert sid == -1 and q[2] > 0
    # walk nodes on the ledge top (surface 1, z = 0.5) as well as the ground
    assert set(nodes.surface_ids[nodes.modes == Mode.WALK.index]) == {0, 1}
    assert np.all(p[nodes.surface_ids == 1][:, 2] == 0.5)


def test_grid_is_complete_against_brute_force(small_experiment):
    world, shape = _world(small_experiment)
    nodes = grid_nodes(world, shape, 0.5, z_max_m=1.5)
    got = {(tuple(q), int(m)) for q, m in zip(nodes.positions_m, nodes.modes)}
    want = set()
    ticks = np.arange(0, 6.0001, 0.5)
    for x in ticks:
        for y in ticks:
            for z in (0.0, 0.5):
                if state_rejection(world, shape, (x, y, z), Mode.WALK) is None:
                    want.add(((x, y, z), Mode.WALK.index))
            for z in np.arange(0.5, 1.5001, 0.5):
                if ((x, y, z), Mode.WALK.index) not in want and state_rejection(world, shape, (x, y, z), Mode.FLY) is None:
                    want.add(((x, y, z), Mode.FLY.index))
    assert got == want


def test_grid_is_26_connected_in_free_space():
    exp = experiment_from_dict(
        {"world": {"bounds": {"min": [0, 0, 0], "max": [4, 4, 4]}}, "start": {"position": [1, 1, 0]}, "goal": {"position": [3, 3, 0]}},
        "open.yaml",
    )
    world, shape = _world(exp)
    nodes = grid_nodes(world, shape, 0.5, modes=(Mode.FLY,))
    config = exp.planner.model_copy(update={"radius": grid_radius_m(0.5), "modes": (Mode.FLY,), "improve": 0})
    planner = MultiModalPlanner(exp.world, exp.robot, exp.costs, config, nodes=nodes).build()
    degree = np.bincount(planner.edges.ravel(), minlength=len(nodes))
    centre = np.flatnonzero(np.all(nodes.positions_m == [2.0, 2.0, 2.0], axis=1))[0]
    assert degree[centre] == 26
    lengths = np.linalg.norm(nodes.positions_m[planner.edges[:, 0]] - nodes.positions_m[planner.edges[:, 1]], axis=1)
    assert lengths.max() == pytest.approx(math.sqrt(3) * 0.5)


def test_grid_path_energy_equals_breakdown_and_is_graph_optimal(small_experiment):
    exp = small_experiment
    world, shape = _world(exp)
    nodes = grid_nodes(world, shape, 0.25)
    # the raw A* path: refinement would leave the lattice
    config = exp.planner.model_copy(update={"radius": grid_radius_m(0.25), "refine": False, "improve": 0})
    planner = MultiModalPlanner(exp.world, exp.robot, exp.costs, config, nodes=nodes).build()
    result = planner.query(exp.start, exp.goal)
    assert result.solved
    model = EnergyModel.from_config(exp.costs)
    b = result.breakdown
    readme = readme_energy_J(exp.costs, result_waypoints(result))  # the energy recomputed from the waypoints
    assert result.energy_J == pytest.approx(readme["total_J"], rel=1e-9)
    assert (b.walk_J, b.fly_J, b.climb_J, b.transition_J) == pytest.approx((readme["walk_J"], readme["fly_J"], readme["climb_J"], readme["transition_J"]), rel=1e-9, abs=1e-9)
    # the path must fly the wall: walk, then fly, then walk again
    assert b.transitions >= 2 and b.walk_m > 0 and b.fly_m > 0
    # every edge of the path is a valid lattice edge by the exact (fcl) rules
    wp = result.waypoints
    for a, c in zip(wp[:-1], wp[1:]):
        assert edge_rejection(world, shape, config.radius, config.modes, a.position, a.mode, c.position, c.mode) is None
    # symmetric weights + the per-query offset give the directed energy of the edge model A* optimises
    z0, z1 = exp.start.position[2], exp.goal.position[2]
    pp, mm = result.positions(), result.mode_indices()
    directed = sum(edge_energy_J(model, pp[i], mm[i], pp[i + 1], mm[i + 1]) for i in range(len(pp) - 1))
    assert result.roadmap_weight_J + weight_offset_J(model, z0, z1, exp.start.mode.index, exp.goal.mode.index) == pytest.approx(directed, rel=1e-9)
    # A* found the cheapest path of the graph: Dijkstra over the same edges and weights
    p, m = nodes.positions_m, nodes.modes
    e = planner.edges
    w = edge_weights_J(model, p[e[:, 0]], m[e[:, 0]], p[e[:, 1]], m[e[:, 1]])
    graph = coo_matrix((w, (e[:, 0], e[:, 1])), shape=(len(p), len(p))).tocsr()
    find = lambda q, mode: int(np.flatnonzero(np.all(p == q, axis=1) & (m == mode.index))[0])  # noqa: E731
    s, g = find(exp.start.position, exp.start.mode), find(exp.goal.position, exp.goal.mode)
    best = dijkstra(graph, directed=False, indices=s)[g]
    assert result.roadmap_weight_J == pytest.approx(best, rel=1e-9)


def test_run_grid_reports_build_and_query(small_experiment):
    run, result = run_grid(small_experiment, 0.5)
    assert run.status == "solved" and run.method == "grid"
    assert run.nodes == result.roadmap.n_nodes and run.edges == result.roadmap.n_edges
    assert run.build_s > 0 and run.query_s > 0 and run.total_s == pytest.approx(run.build_s + run.query_s + run.refine_s)
    assert run.energy_J == pytest.approx(sum(v for k, v in run.energy_breakdown.items() if k.endswith("_J")))
