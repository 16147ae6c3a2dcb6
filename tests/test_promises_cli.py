"""README promises of the command line and the API that no other test covered (the quick ones).

Each runs on a small world: `compare --json`, `view --edges`, BIT* in
`bench compare`, `costs calibrate`, exit code 1 (no path) from `simulate`
and `run`, and a reused roadmap answering like a freshly built one.
"""

import base64
import json
import re
import subprocess
import sys

import numpy as np
import pytest
import yaml

import mmplan
from mmplan.config import CostConfig, PoseConfig, experiment_from_dict
from mmplan.modes import Mode
from mmplan.planner import MultiModalPlanner
from tests.conftest import MINIMAL

# a low wall across the field: walking alone cannot pass, a short hop over it can
HOP = {
    "world": {"bounds": {"min": [0, 0, 0], "max": [7, 4, 3]}, "boxes": [{"name": "low wall", "center": [3.5, 2.0, 0.15], "size": [0.3, 4.0, 0.3]}]},
    "start": {"position": [1.5, 2.0, 0.0], "mode": "walk"},
    "goal": {"position": [5.5, 2.0, 0.0], "mode": "walk"},
    "planner": {"walk_nodes": 60, "fly_nodes": 60, "radius": 2.0, "seed": 0},
}


def mmplan_cli(*args, cwd=None, timeout=300):
    return subprocess.run([sys.executable, "-m", "mmplan.cli", *map(str, args)], capture_output=True, text=True, cwd=cwd, timeout=timeout)


@pytest.fixture
def hop_yaml(tmp_path):
    path = tmp_path / "hop.yaml"
    path.write_text(yaml.safe_dump(HOP))
    return path


def test_compare_json_holds_the_three_results_it_prints(tmp_path, hop_yaml):
    out = tmp_path / "cmp.json"
    proc = mmplan_cli("compare", hop_yaml, "--json", out)
    assert proc.returncode == 0, proc.stderr
    data = json.loads(out.read_text())
    assert set(data) == {"multi-modal", "flight only", "walking only"}
    mm, fly, walk = data["multi-modal"], data["flight only"], data["walking only"]
    assert mm["status"] == fly["status"] == "solved" and walk["status"] == "no_path" and walk["energy_J"] is None
    assert mm["modes"] == ["walk", "fly"] and fly["modes"] == ["fly"] and walk["modes"] == ["walk"]
    assert mm["energy_J"] < fly["energy_J"]
    for label, result in (("multi-modal", mm), ("flight only", fly)):
        row = next(line for line in proc.stdout.splitlines() if line.startswith(label))
        assert f"{result['energy_J']:.1f}" in row
    saved = 100 * (1 - mm["energy_J"] / fly["energy_J"])
    assert f"multi-modal saves {saved:.1f}%" in proc.stdout
    assert not list(tmp_path.glob("*.tmp"))


def test_compare_exits_1_when_the_multi_modal_plan_has_no_path(tmp_path, hop_yaml):
    out = tmp_path / "cmp.json"
    proc = mmplan_cli("compare", hop_yaml, "--set", "planner.radius=0.3", "--json", out)
    assert proc.returncode == 1, proc.stderr
    assert json.loads(out.read_text())["multi-modal"]["status"] == "no_path"


def _line_segments(html: str, path: str) -> int:
    """Number of segments in the page's set_object of ``path`` (0 if the page has none)."""
    import umsgpack

    for blob in re.findall(r'fetch\("data:application/octet-binary;base64,([A-Za-z0-9+/=]+)"\)', html):
        cmd = umsgpack.unpackb(base64.b64decode(blob))
        if cmd["type"] == "set_object" and cmd["path"] == path:
            positions = cmd["object"]["geometries"][0]["data"]["attributes"]["position"]["array"]
            floats = len(positions.data) // 4 if hasattr(positions, "data") else len(positions)
            return floats // 6
    return 0


@pytest.mark.slow
def test_view_edges_draws_every_roadmap_edge_and_only_with_the_flag(tmp_path, hop_yaml):
    pytest.importorskip("meshcat")
    plan_json = tmp_path / "plan.json"
    assert mmplan_cli("plan", hop_yaml, "--json", plan_json).returncode == 0
    n_edges = json.loads(plan_json.read_text())["roadmap"]["edges"]
    with_edges, without = tmp_path / "edges.html", tmp_path / "plain.html"
    assert mmplan_cli("view", hop_yaml, "--html", with_edges, "--edges").returncode == 0
    assert mmplan_cli("view", hop_yaml, "--html", without).returncode == 0
    assert n_edges > 100
    assert _line_segments(with_edges.read_text(), "/meshcat/mmplan/roadmap/edges") == n_edges
    assert _line_segments(without.read_text(), "/meshcat/mmplan/roadmap/edges") == 0


def test_bench_compare_runs_bit_star_on_the_same_objective(tmp_path, hop_yaml):
    js, log = tmp_path / "cmp.json", tmp_path / "cmp.log"
    proc = mmplan_cli("bench", "compare", hop_yaml, "--seeds", "1", "--planners", "mm_prm,bit_star", "--time", "1.0", "--json", js, "--log", log)
    assert proc.returncode == 0, proc.stderr
    runs = {r["planner"]: r for r in json.loads(js.read_text())["runs"]}
    assert set(runs) == {"mm_prm", "bit_star"}
    bit = runs["bit_star"]
    assert bit["solved"], bit
    # it hopped the wall (its graph size is not read: BIT*'s planner data leak nanobind objects)
    assert bit["fly_m"] > 0 and bit["graph_states"] is None
    # the same energy objective: the edge model A* optimises (start and goal at one height and on the ground, so
    # no offset); the reported energy adds what depends on neighbouring edges (turns, the flight profile's corners)
    assert np.isfinite(bit["energy_J"]) and bit["energy_J"] == pytest.approx(bit["cost"], rel=0.1)
    assert "BIT" in proc.stdout and "geometric_BITstar" in log.read_text()


@pytest.mark.slow
def test_costs_calibrate_writes_a_table_the_planner_can_use(tmp_path):
    out = tmp_path / "costs.yaml"
    proc = mmplan_cli("costs", "calibrate", "--out", out)
    assert proc.returncode == 0, proc.stderr
    assert f"wrote {out}" in proc.stdout
    table = yaml.safe_load(out.read_text())
    costs = CostConfig(**table)
    assert costs.source.startswith("calibrated on the tracking stack")
    assert 0 < costs.walk_power_W / costs.walk_speed_mps < costs.hover_power_W / costs.flight_speed_mps  # walking is the cheap mode
    # the printed summary is the table's
    assert f"P_f (flight)            = {costs.hover_power_W:.1f} W" in proc.stdout
    experiment = experiment_from_dict({**HOP, "costs": table}, "hop.yaml")
    result = mmplan.plan(experiment)
    assert result.solved and result.cost_model["hover_power_W"] == costs.hover_power_W


@pytest.mark.parametrize("command", ["simulate", "run"])
def test_simulate_and_run_exit_1_without_a_path_and_write_only_the_plan(command, tmp_path, hop_yaml):
    if command == "run":
        pytest.importorskip("meshcat")
    out = tmp_path / "out"
    proc = mmplan_cli(command, hop_yaml, "--set", "planner.modes=[walk]", "--out", out)
    assert proc.returncode == 1, proc.stderr
    assert "no path: from the start the roadmap reaches" in proc.stdout and "Traceback" not in proc.stderr
    assert sorted(p.name for p in out.iterdir()) == ["plan.json"]
    assert json.loads((out / "plan.json").read_text())["status"] == "no_path"


def test_a_reused_roadmap_answers_each_query_as_a_fresh_one():
    # improve=0: improvement rounds add their nodes to the planner's roadmap, so with them a later
    # query may see an earlier query's samples (documented); the roadmap itself is what is reused
    e = experiment_from_dict(MINIMAL, "minimal.yaml", ["planner.improve=0"])
    queries = [
        (e.start, e.goal),
        (e.start, PoseConfig(position=(18, 3, 0), mode=Mode.WALK)),
        (PoseConfig(position=(15, 5, 0), mode=Mode.WALK), PoseConfig(position=(5, 15, 3), mode=Mode.FLY)),
        (PoseConfig(position=(3, 17, 0), mode=Mode.WALK), e.goal),  # the first goal again, from elsewhere
    ]
    planner = MultiModalPlanner.from_experiment(e).build()
    for start, goal in queries:
        reused = planner.query(start, goal)
        fresh = mmplan.plan(e.model_copy(update={"start": start, "goal": goal}))
        assert reused.solved and fresh.solved, (start, goal)
        assert reused.energy_J == fresh.energy_J
        assert [(w.position.tolist(), w.mode) for w in reused.waypoints] == [(w.position.tolist(), w.mode) for w in fresh.waypoints]
        assert reused.roadmap.n_nodes == fresh.roadmap.n_nodes == 600
