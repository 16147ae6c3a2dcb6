"""Planner features for large sites: node counts from densities, size refusal, improvement rounds,
refinement budget, saved roadmaps, goal equal to start, walkable-box rims."""

import json
import subprocess
import sys

import numpy as np
import pytest

from mmplan.costs.energy import edge_energy_J, weight_offset_J
from mmplan.config import PAPER_FLY_DENSITY_PER_M3, PAPER_WALK_DENSITY_PER_M2, PlannerConfig, PoseConfig, experiment_from_dict, load_experiment
from mmplan.errors import ConfigError
from mmplan.modes import Mode
from mmplan.planner import MultiModalPlanner, plan
from mmplan.roadmap_file import load_roadmap, save_roadmap
from mmplan.statespaces.robot import RobotShape
from mmplan.statespaces.validity import edge_rejection, state_is_valid
from mmplan.world import World, swept_boxes_collide
from tests.conftest import CONFIGS, MINIMAL


def _with(experiment, **planner):
    return experiment.model_copy(update={"planner": experiment.planner.model_copy(update=planner)})


def test_auto_node_counts_are_the_papers_on_env_a_and_scale_with_the_site():
    env_a = load_experiment(CONFIGS / "env_a.yaml")
    auto = _with(env_a, walk_nodes="auto", fly_nodes="auto")
    assert MultiModalPlanner.from_experiment(auto).node_counts() == (300, 300)
    big = dict(MINIMAL, world={"bounds": {"min": [0, 0, 0], "max": [40, 40, 8]}, "boxes": []}, planner={"seed": 0})
    n_walk, n_fly = MultiModalPlanner.from_experiment(experiment_from_dict(big, "big.yaml")).node_counts()
    assert n_walk == pytest.approx(PAPER_WALK_DENSITY_PER_M2 * (40 - 0.72) ** 2, abs=1)
    assert n_fly == pytest.approx(PAPER_FLY_DENSITY_PER_M3 * 40 * 40 * 8, abs=1)
    given = _with(env_a, walk_nodes=123, fly_nodes=45, improve=0)
    assert MultiModalPlanner.from_experiment(given).build().nodes.count(Mode.WALK) == 123


@pytest.mark.parametrize("field, value", [("walk_nodes", True), ("walk_nodes", "300"), ("fly_nodes", -1), ("improve", 1.5), ("improve", True), ("refine_max_checks", "10"), ("radius", float("inf"))])
def test_bad_planner_values_are_refused_naming_the_field(field, value):
    with pytest.raises(ConfigError) as err:
        experiment_from_dict(dict(MINIMAL, planner={field: value}), "x.yaml")
    assert f"planner.{field}" in str(err.value) and "\n" not in str(err.value)


def test_a_roadmap_too_big_for_the_machine_is_refused_before_building(minimal_experiment):
    huge = _with(minimal_experiment, walk_nodes=1_000_000_000)
    with pytest.raises(ConfigError, match=r"planner.walk_nodes = 1000000000: the roadmap would have about .* candidate edges and need .* GB of memory"):
        plan(huge)
    dense = _with(minimal_experiment, walk_nodes="auto", walk_density_per_m2=5000.0)
    with pytest.raises(ConfigError, match=r"planner.walk_density_per_m2 = 5000.0 \(\d+ walk nodes\)"):
        MultiModalPlanner.from_experiment(dense).build()
    est = MultiModalPlanner.from_experiment(_with(minimal_experiment, walk_nodes=15000, fly_nodes=15000)).estimate()
    assert est.candidate_edges > 1e6 and est.memory_bytes > 1.5e9  # over a 1.5 GB limit: refused unless forced


def test_no_path_message_names_what_to_raise(minimal_experiment):
    r = plan(_with(minimal_experiment, walk_nodes=20, fly_nodes=5, improve=0))
    assert r.status == "no_path"
    assert "raise planner.walk_nodes (now 20), planner.fly_nodes (now 5) or planner.radius (now 4 m)" in r.message
    auto = plan(_with(minimal_experiment, walk_nodes="auto", fly_nodes="auto", walk_density_per_m2=0.05, fly_density_per_m3=0.002, improve=0))
    assert auto.status == "no_path" and "planner.walk_density_per_m2 (now 0.05)" in auto.message and "planner.fly_density_per_m3 (now 0.002)" in auto.message


def test_goal_equal_to_start_is_solved_at_zero_energy(minimal_experiment):
    e = minimal_experiment.model_copy(update={"goal": minimal_experiment.start})
    r = plan(e)
    assert r.solved and r.energy_J == 0.0 and len(r.waypoints) == 2
    assert r.waypoints[0].position.tolist() == r.waypoints[1].position.tolist() == list(e.start.position)


def test_improvement_rounds_never_raise_the_energy_and_are_reproducible(minimal_experiment):
    e = _with(minimal_experiment, improve=3, improve_samples=120)
    a, b = plan(e), plan(e)
    energies = [r["energy_J"] for r in a.improvement]
    assert [r["round"] for r in a.improvement] == [0, 1, 2, 3]
    assert all(x >= y for x, y in zip(energies, energies[1:])) and a.energy_J == energies[-1]
    assert a.improvement[-1]["nodes"] > a.improvement[0]["nodes"] == 600
    assert all(r["time_s"] >= 0 for r in a.improvement) and json.dumps(a.to_dict()["improvement"], allow_nan=False)
    assert a.energy_J == b.energy_J and [w.position.tolist() for w in a.waypoints] == [w.position.tolist() for w in b.waypoints]
    none = plan(_with(minimal_experiment, improve=0))
    assert len(none.improvement) == 1 and a.energy_J <= none.energy_J


def test_refinement_stops_within_its_check_budget(minimal_experiment):
    free = plan(_with(minimal_experiment, improve=0))
    capped = plan(_with(minimal_experiment, improve=0, refine_max_checks=30))
    assert capped.energy_J <= capped.roadmap_energy_J  # never worse than the A* path
    assert free.energy_J < capped.energy_J  # the budget stopped it early


def test_saved_roadmap_gives_the_same_plan_and_refuses_other_experiments(minimal_experiment, tmp_path):
    e = _with(minimal_experiment, improve=0)
    planner = MultiModalPlanner.from_experiment(e).build()
    path = save_roadmap(tmp_path / "map.npz", e, planner.nodes, planner.edges)
    fresh = planner.query(e.start, e.goal)
    reused = plan(e, roadmap=path)
    assert reused.energy_J == fresh.energy_J and reused.roadmap.n_edges == fresh.roadmap.n_edges
    moved = e.model_copy(update={"world": e.world.model_copy(update={"boxes": e.world.boxes[:1]})})
    with pytest.raises(ConfigError, match="roadmap built for another world, robot, costs, radius, modes or friction gait"):
        plan(moved, roadmap=path)
    # the same world, but a friction-gait table whose trot on this ground is slower: other edge costs
    walk = e.simulation.walk
    slower = e.model_copy(update={"simulation": e.simulation.model_copy(update={"walk": walk.model_copy(update={"friction_gait": walk.friction_gait[:1]})})})
    assert walk.gait_at(e.model.ground.mu_c).speed_mps > slower.simulation.walk.gait_at(e.model.ground.mu_c).speed_mps
    with pytest.raises(ConfigError, match="friction gait"):
        plan(slower, roadmap=path)
    (tmp_path / "junk.npz").write_bytes(b"not a zip")
    with pytest.raises(ConfigError, match="not an mmplan roadmap file"):
        load_roadmap(tmp_path / "junk.npz")


def test_cli_roadmap_build_then_query_many_pairs(tmp_path):
    cli = [sys.executable, "-m", "mmplan.cli"]
    exp = CONFIGS / "env_a.yaml"
    out = tmp_path / "map.npz"
    build = subprocess.run([*cli, "roadmap", "build", str(exp), "--out", str(out), "--set", "planner.improve=0"], capture_output=True, text=True, timeout=300)
    assert build.returncode == 0, build.stderr
    queries = tmp_path / "q.yaml"
    queries.write_text("queries:\n  - {start: {position: [2, 2, 0]}, goal: {position: [17, 17, 1]}}\n  - {start: {position: [2, 2, 0]}, goal: {position: [18, 3, 0]}}\n")
    q = subprocess.run([*cli, "query", str(out), str(queries), "--json", str(tmp_path / "r.json")], capture_output=True, text=True, timeout=300)
    assert q.returncode == 0, q.stderr
    results = json.loads((tmp_path / "r.json").read_text())["results"]
    assert [r["status"] for r in results] == ["solved", "solved"] and [r["query"] for r in results] == [0, 1]
    stale = subprocess.run([*cli, "plan", str(CONFIGS / "env_b.yaml"), "--roadmap", str(out)], capture_output=True, text=True, timeout=300)
    assert stale.returncode == 2 and stale.stderr.count("\n") == 1 and "roadmap built for another" in stale.stderr


def test_walkable_box_sides_are_inflated_but_its_top_stays_walkable():
    config = experiment_from_dict(MINIMAL, "m.yaml")
    world = World.from_experiment(config)
    shape = RobotShape.from_config(config.robot)
    m = config.robot.safety_margin_m
    assert world.margin_m == m > 0
    # the platform (4 x 4 m, top at z = 2) is centred on (17, 17)
    over_edge = (np.array([[16.0, 14.0, 2.0 + 0.05]]), np.array([[16.0, 16.0, 2.0 + 0.05]]))
    assert swept_boxes_collide(world, *over_edge, 0.45, 0.45, 0.02, 0.3)[0]  # skims the edge: within the margin
    high = (over_edge[0] + [0, 0, m], over_edge[1] + [0, 0, m])
    assert not swept_boxes_collide(world, *high, 0.45, 0.45, 0.02, 0.3)[0]  # margin above the rim: free
    assert state_is_valid(world, shape, [17.0, 17.0, 2.0], Mode.WALK) and state_is_valid(world, shape, [17.0, 17.0, 2.0], Mode.FLY)
    landing = edge_rejection(world, shape, 4.0, (Mode.WALK, Mode.FLY), [17.0, 17.0, 2.6], Mode.FLY, [17.0, 17.0, 2.0], Mode.WALK)
    assert landing is None
    assert world.box_label(len(config.world.boxes)) == "box 1"  # a rim is named after its platform


def test_cli_goal_equal_to_start_and_a_roadmap_too_big(tmp_path):
    cli = [sys.executable, "-m", "mmplan.cli", "plan", str(CONFIGS / "env_a.yaml")]
    same = subprocess.run([*cli, "--set", "goal.position=[2,2,0]", "--set", "planner.improve=0"], capture_output=True, text=True, timeout=300)
    assert same.returncode == 0 and "energy: 0.0 J" in same.stdout, same.stderr
    huge = subprocess.run([*cli, "--set", "planner.walk_nodes=1000000000", "--json", str(tmp_path / "p.json")], capture_output=True, text=True, timeout=300)
    assert huge.returncode == 2 and huge.stderr.count("\n") == 1 and "planner.walk_nodes = 1000000000" in huge.stderr
    assert not (tmp_path / "p.json").exists()


def test_a_query_does_not_depend_on_the_queries_before_it(minimal_experiment):
    """Improvement samples, starts and goals of earlier queries stay in PRM's graph (it cannot remove
    states), but a query's answer is the one a fresh planner gives, bit for bit, in any order."""
    e = _with(minimal_experiment, improve=2, improve_samples=100)
    goals = [PoseConfig(position=(17, 17, 2)), PoseConfig(position=(5, 15, 3), mode=Mode.FLY), PoseConfig(position=(18, 3, 0))]

    def answer(r):
        return r.energy_J, [(w.position.tolist(), w.mode) for w in r.waypoints], [x["energy_J"] for x in r.improvement]

    alone = [answer(MultiModalPlanner.from_experiment(e).query(e.start, g)) for g in goals]
    rebuilds = 0
    for order in ((0, 1, 2), (2, 1, 0), (1, 0, 1)):
        planner = MultiModalPlanner.from_experiment(e).build()
        for k in order:
            assert answer(planner.query(e.start, goals[k])) == alone[k], (order, k)
        rebuilds += planner.rebuilds
        assert planner.roadmap.n_nodes == 600  # the roadmap as built
    assert rebuilds > 0  # some later query's path met an earlier query's samples: PRM's graph was rebuilt without them


def test_improvement_stops_at_its_wall_clock_cap(minimal_experiment):
    uncapped = plan(_with(minimal_experiment, improve=3, improve_samples=60))
    assert [r["round"] for r in uncapped.improvement] == [0, 1, 2, 3]
    capped = plan(_with(minimal_experiment, improve=3, improve_samples=60, improve_time_s=1e-9))
    assert [r["round"] for r in capped.improvement] == [0]  # no round starts after the cap
    assert capped.energy_J == capped.improvement[0]["energy_J"] >= uncapped.energy_J
    with pytest.raises(ConfigError, match="planner.improve_time_s"):
        experiment_from_dict(dict(MINIMAL, planner={"improve_time_s": 0}), "x.yaml")


def test_a_query_state_at_a_node_position_in_the_other_mode_is_its_own_state(minimal_experiment):
    """A fly goal exactly at a walk node's base point: its edges are fly edges (fly body, flight
    energy), not the walk node's, so A*'s weights are the path's energy and every edge is valid."""
    e = _with(minimal_experiment, improve=0, refine=False)
    planner = MultiModalPlanner.from_experiment(e).build()
    walk = np.flatnonzero(planner.nodes.modes == Mode.WALK.index)
    node = next(i for i in walk if state_is_valid(planner.world, planner.shape, planner.nodes.positions_m[i], Mode.FLY) and planner.nodes.positions_m[i][0] > 12)
    for mode in (Mode.FLY, Mode.WALK):
        goal = PoseConfig(position=tuple(planner.nodes.positions_m[node]), mode=mode)
        r = planner.query(e.start, goal)
        assert r.solved and r.waypoints[-1].mode is mode
        offset = weight_offset_J(planner.energy, e.start.position[2], goal.position[2], e.start.mode.index, mode.index)
        pp, mm = r.positions(), r.mode_indices()  # refine=False: the waypoints are A*'s roadmap path
        directed = sum(edge_energy_J(planner.energy, pp[i], mm[i], pp[i + 1], mm[i + 1]) for i in range(len(pp) - 1))
        assert directed == pytest.approx(r.roadmap_weight_J + offset, rel=1e-9)
        for a, b in zip(r.waypoints, r.waypoints[1:]):
            assert edge_rejection(planner.world, planner.shape, 4.0, planner.modes, a.position, a.mode, b.position, b.mode) is None


def test_improvement_samples_include_rim_corners_beside_the_boxes_the_path_grazes(minimal_experiment):
    """Half of the samples beside a box put the flying body just above its top: where a flight
    over the wall (or onto a platform) clears it."""
    from mmplan.planner import improvement_nodes

    planner = MultiModalPlanner.from_experiment(minimal_experiment)
    world, shape = planner.world, planner.shape
    path = np.array([[8.0, 6.0, 0.0], [8.5, 6.0, 4.5], [11.5, 6.0, 4.5], [12.0, 6.0, 0.0]])
    modes = np.array([Mode.WALK.index, Mode.FLY.index, Mode.FLY.index, Mode.WALK.index])
    config = minimal_experiment.planner.model_copy(update={"improve_samples": 300})
    nodes = improvement_nodes(world, shape, path, modes, config, 4)  # round 4: gaps up to R/4 / 8 = 0.125 m
    wall = 0  # the first box: centre (10, 10, 2), 1 x 12 x 4 m, inflated by the margin
    top = world.box_center_m[wall, 2] + world.box_half_m[wall, 2]
    fly = nodes.positions_m[nodes.modes == Mode.FLY.index]
    beside = np.abs(fly[:, 0] - 10.0) > world.box_half_m[wall, 0] + shape.fly.turn_radius_m - 1e-9
    bottom = fly[:, 2] + shape.fly.clearance_m
    corner = beside & (bottom > top) & (bottom <= top + config.radius / 32.0)
    assert corner.sum() >= 15  # uniform heights beside the wall would put about 2 there
    again = improvement_nodes(world, shape, path, modes, config, 4)
    assert np.array_equal(again.positions_m, nodes.positions_m)  # seeded by seed and round
