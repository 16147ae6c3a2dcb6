import numpy as np
import pytest
import scipy.sparse as sp
from scipy.sparse.csgraph import dijkstra

from mmplan.config import PoseConfig
from mmplan.costs.energy import edge_energy_J, edge_weights_J, weight_offset_J
from mmplan.errors import ConfigError, WorldError
from mmplan.modes import Mode
from mmplan.planner import MultiModalPlanner, plan
from mmplan.statespaces.validity import edge_rejection
from tests.energy_formula import readme_energy_J, result_waypoints


def assert_path_is_valid(planner: MultiModalPlanner, result, experiment):
    wps = result.waypoints
    assert wps[0].position.tolist() == list(experiment.start.position) and wps[0].mode is experiment.start.mode
    assert wps[-1].position.tolist() == list(experiment.goal.position) and wps[-1].mode is experiment.goal.mode
    for a, b in zip(wps[:-1], wps[1:]):
        # refined paths may shortcut past R, the roadmap's connection radius; every other rule holds
        reason = edge_rejection(planner.world, planner.shape, np.inf, planner.modes, a.position, a.mode, b.position, b.mode)
        assert reason is None, f"edge {a.position} ({a.mode.value}) -> {b.position} ({b.mode.value}): {reason}"
        if a.mode is Mode.WALK and b.mode is Mode.WALK:
            assert a.position[2] == b.position[2]


def test_shipped_environments_plan_valid_paths_that_beat_flight_only(shipped_experiment):
    e = shipped_experiment
    planner = MultiModalPlanner.from_experiment(e)
    result = planner.query(e.start, e.goal)
    assert result.solved, result.message
    assert_path_is_valid(planner, result, e)
    b = result.breakdown
    readme = readme_energy_J(e.costs, result_waypoints(result))  # the energy recomputed from the waypoints
    assert result.energy_J == pytest.approx(readme["total_J"], rel=1e-9)
    assert (b.walk_J, b.fly_J, b.climb_J, b.transition_J, b.turn_J, b.walk_run_J) == pytest.approx(
        (readme["walk_J"], readme["fly_J"], readme["climb_J"], readme["transition_J"], readme["turn_J"], readme["walk_run_J"]), rel=1e-9, abs=1e-9
    )
    assert b.total_J == pytest.approx(result.energy_J, rel=1e-12)  # the breakdown sums to the energy
    # the edge model A* optimises: directed totals are the symmetric weights plus the per-query offset
    p, m = result.positions(), result.mode_indices()
    directed = sum(edge_energy_J(planner.energy, p[i], m[i], p[i + 1], m[i + 1]) for i in range(len(p) - 1))
    weights = edge_weights_J(planner.energy, p[:-1], m[:-1], p[1:], m[1:]).sum()
    assert directed == pytest.approx(weights + weight_offset_J(planner.energy, p[0, 2], p[-1, 2], m[0], m[-1]), rel=1e-12)
    assert result.energy_J <= result.roadmap_energy_J
    t = result.to_dict()["time_to_goal_s"]  # one surface: walking at the planner's speed throughout
    assert t["walk"] == pytest.approx(b.walk_m / e.costs.walk_speed_mps, rel=1e-9) and t["fly"] == b.fly_s
    assert t["transformations"] == pytest.approx(b.transitions * e.costs.transition_time_s, rel=1e-12)
    assert t["total"] == pytest.approx(t["walk"] + t["fly"] + t["transformations"], rel=1e-12)
    assert b.transitions >= 2 and b.fly_m > 0 and b.walk_m > 0  # each environment needs a flight phase
    flight_only = plan(e, modes=[Mode.FLY])
    assert flight_only.solved
    assert all(w.mode is Mode.FLY for w in flight_only.waypoints[1:-1])
    assert flight_only.breakdown.walk_m == 0
    assert result.energy_J < flight_only.energy_J


def test_ompl_roadmap_is_the_batch_decided_graph(minimal_experiment):
    planner = MultiModalPlanner.from_experiment(minimal_experiment).build()
    assert planner.ompl_milestones == len(planner.nodes) == 600
    assert planner.ompl_edges == len(planner.edges) == planner.table.n_valid
    assert planner.roadmap.n_edges == planner.ompl_edges


def test_astar_returns_the_dijkstra_optimum(minimal_experiment):
    e = minimal_experiment.model_copy(update={"planner": minimal_experiment.planner.model_copy(update={"improve": 0})})  # A* on the roadmap as built
    planner = MultiModalPlanner.from_experiment(e).build()
    result = planner.query(e.start, e.goal)
    P, M = planner.nodes.positions_m, planner.nodes.modes
    n = len(P)
    allP = np.vstack([P, e.start.position, e.goal.position])
    allM = np.concatenate([M, [e.start.mode.index, e.goal.mode.index]])
    edges = [tuple(x) for x in planner.edges]
    for q in (n, n + 1):
        for j in range(n):
            if edge_rejection(planner.world, planner.shape, e.planner.radius, planner.modes, allP[q], Mode.from_index(allM[q]), allP[j], Mode.from_index(allM[j])) is None:
                edges.append((q, j))
    E = np.array(edges)
    w = edge_weights_J(planner.energy, allP[E[:, 0]], allM[E[:, 0]], allP[E[:, 1]], allM[E[:, 1]])
    graph = sp.coo_matrix((w, (E[:, 0], E[:, 1])), shape=(n + 2, n + 2)).tocsr()
    best = dijkstra(graph, directed=False, indices=n)[n + 1]
    assert result.roadmap_weight_J == pytest.approx(best, rel=1e-12)


def test_same_seed_same_path_bit_for_bit(minimal_experiment):
    a, b = plan(minimal_experiment), plan(minimal_experiment)
    assert a.energy_J == b.energy_J
    assert [w.position.tolist() for w in a.waypoints] == [w.position.tolist() for w in b.waypoints]
    other = plan(minimal_experiment.model_copy(update={"planner": minimal_experiment.planner.model_copy(update={"seed": 1})}))
    assert other.energy_J != a.energy_J


def test_one_roadmap_answers_many_queries(minimal_experiment):
    e = minimal_experiment
    planner = MultiModalPlanner.from_experiment(e).build()
    edges_before = planner.ompl_edges
    goals = [PoseConfig(position=(17, 17, 2), mode=Mode.WALK), PoseConfig(position=(18, 3, 0), mode=Mode.WALK), PoseConfig(position=(5, 15, 3), mode=Mode.FLY)]
    energies = []
    for goal in goals:
        r = planner.query(e.start, goal)
        assert r.solved, r.message
        assert_path_is_valid(planner, r, e.model_copy(update={"goal": goal}))
        energies.append(r.energy_J)
    assert planner.ompl_milestones >= 600 and planner.ompl_edges >= edges_before
    again = planner.query(e.start, goals[0])
    assert again.energy_J <= energies[0] + 1e-9  # the roadmap only grows


def test_walking_only_reports_what_the_start_reaches(minimal_experiment):
    r = plan(minimal_experiment, modes=[Mode.WALK])
    assert r.status == "no_path" and not r.waypoints
    assert "from the start the roadmap reaches" in r.message and "0 fly" in r.message
    assert r.extra["reachable_nodes"] > 100 and r.extra["closest_to_goal_m"] > 1.0
    assert r.to_dict()["energy_J"] is None


@pytest.mark.parametrize(
    "field, pose, expected",
    [
        ("start", PoseConfig(position=(10, 10, 0), mode=Mode.WALK), "start.position = [10.0, 10.0, 0.0] (walk): in collision"),
        ("start", PoseConfig(position=(25, 2, 0), mode=Mode.WALK), "outside the world bounds"),
        ("goal", PoseConfig(position=(17, 17, 1.0), mode=Mode.WALK), "goal.position = [17.0, 17.0, 1.0] (walk): not on a walkable surface"),
        ("goal", PoseConfig(position=(2, 2, 0.5), mode=Mode.WALK), "not on a walkable surface"),
    ],
)
def test_unusable_start_or_goal_is_a_world_error(minimal_experiment, field, pose, expected):
    e = minimal_experiment.model_copy(update={field: pose})
    with pytest.raises(WorldError) as err:
        plan(e)
    assert expected in str(err.value)


def test_fly_goal_with_walking_only_is_a_config_error(minimal_experiment):
    e = minimal_experiment.model_copy(update={"goal": PoseConfig(position=(5, 5, 3), mode=Mode.FLY)})
    with pytest.raises(ConfigError, match="goal.mode = fly, but planner.modes = \\[walk\\]"):
        plan(e, modes=[Mode.WALK])


@pytest.mark.slow  # end to end: a few to 15 s
def test_fcl_in_the_callbacks_gives_the_same_roadmap_and_path(minimal_experiment):
    e = minimal_experiment.model_copy(update={"planner": minimal_experiment.planner.model_copy(update={"walk_nodes": 80, "fly_nodes": 80})})
    fast = MultiModalPlanner.from_experiment(e).build()
    slow = MultiModalPlanner.from_experiment(e, batch_edges=False).build()
    as_set = lambda edges: {tuple(sorted(e)) for e in edges.tolist()}
    assert len(fast.edges) > 500 and as_set(fast.edges) == as_set(slow.edges)
    assert slow.motion_checks["table"] == 0 and slow.motion_checks["fcl"] >= len(slow.edges)  # every edge decided by fcl
    a, b = fast.query(e.start, e.goal), slow.query(e.start, e.goal)
    assert a.status == b.status and a.energy_J == b.energy_J
