import json
import subprocess
import sys

import numpy as np
import pytest

from mmplan.config import CostConfig, load_experiment
from mmplan.modes import Mode
from mmplan.statespaces.robot import RobotShape
from mmplan.statespaces.validity import edge_rejection
from mmplan.world import World
from tests.conftest import CONFIGS, ENVIRONMENTS
from tests.energy_formula import readme_energy_J


def run(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "mmplan.cli", *args], capture_output=True, text=True, cwd=cwd, timeout=300)


@pytest.mark.slow
@pytest.mark.parametrize("env", ENVIRONMENTS)
def test_plan_writes_a_complete_json(env, tmp_path):
    out = tmp_path / "plan.json"
    proc = run("plan", str(CONFIGS / f"{env}.yaml"), "--json", str(out))
    assert proc.returncode == 0, proc.stderr
    assert "energy:" in proc.stdout and "roadmap:" in proc.stdout and "timing:" in proc.stdout
    assert "leaked" not in proc.stderr and "Traceback" not in proc.stderr
    d = json.loads(out.read_text())
    assert d["status"] == "solved" and d["seed"] == 0
    b = d["energy_breakdown"]
    assert d["energy_J"] == pytest.approx(b["walk_J"] + b["fly_J"] + b["transition_J"], rel=1e-12)
    assert set(d["distance_m"]) == {"walk", "fly"}
    assert d["roadmap"]["nodes"] == 600 and d["roadmap"]["edges"] > 1000
    assert {"roadmap", "query", "refine", "total"} <= set(d["timing_s"])
    assert d["energy_J"] <= d["roadmap_path_energy_J"]
    assert {"walk_power_W", "walk_speed_mps", "hover_power_W", "flight_speed_mps", "mass_kg", "gravity_mps2", "transition_power_W", "transition_time_s", "formula"} <= set(d["cost_model"])
    assert set(d["robot"]) >= {"walk", "fly", "clearance_m"}
    modes = [w["mode"] for w in d["waypoints"]]
    assert set(modes) == {"walk", "fly"}
    # the energy can be recomputed from the JSON alone, with the README's formula
    c = d["cost_model"]
    costs = CostConfig(**{k: v for k, v in c.items() if k in CostConfig.model_fields})
    readme = readme_energy_J(costs, [(tuple(w["position"]), w["mode"]) for w in d["waypoints"]])
    assert readme["total_J"] == pytest.approx(d["energy_J"], rel=1e-9)
    assert b["walk_J"] == pytest.approx(readme["walk_J"] + readme["walk_run_J"] + readme["turn_J"], rel=1e-9)
    # collision-free and mode-consistent, judged from the JSON against the experiment's world
    e = load_experiment(CONFIGS / f"{env}.yaml")
    world, shape = World.from_experiment(e), RobotShape.from_config(e.robot)
    assert d["waypoints"][0]["position"] == list(e.start.position) and d["waypoints"][-1]["position"] == list(e.goal.position)
    for a, b in zip(d["waypoints"][:-1], d["waypoints"][1:]):
        assert edge_rejection(world, shape, np.inf, (Mode.WALK, Mode.FLY), a["position"], Mode(a["mode"]), b["position"], Mode(b["mode"])) is None
    # and it beats flight only
    fly_json = tmp_path / "fly.json"
    assert run("plan", str(CONFIGS / f"{env}.yaml"), "--modes", "fly", "--json", str(fly_json)).returncode == 0
    fly = json.loads(fly_json.read_text())
    assert fly["energy_breakdown"]["walk_J"] == 0 and d["energy_J"] < fly["energy_J"]


@pytest.mark.slow
def test_set_override_and_same_seed_same_output(tmp_path):
    a, b, c = tmp_path / "a.json", tmp_path / "b.json", tmp_path / "c.json"
    for out, seed in ((a, 3), (b, 3), (c, 4)):
        assert run("plan", str(CONFIGS / "env_b.yaml"), "--set", f"planner.seed={seed}", "--json", str(out)).returncode == 0
    da, db, dc = (json.loads(p.read_text()) for p in (a, b, c))
    assert da["seed"] == 3 and da["waypoints"] == db["waypoints"] and da["energy_J"] == db["energy_J"]
    assert dc["waypoints"] != da["waypoints"]


@pytest.mark.slow
def test_compare_prints_the_three_baselines():
    proc = run("compare", str(CONFIGS / "env_a.yaml"))
    assert proc.returncode == 0, proc.stderr
    for label in ("multi-modal", "flight only", "walking only", "no path", "saves"):
        assert label in proc.stdout


def test_unreachable_goal_exits_1_with_a_reachability_message(tmp_path):
    out = tmp_path / "no.json"
    proc = run("plan", str(CONFIGS / "env_a.yaml"), "--modes", "walk", "--json", str(out))
    assert proc.returncode == 1
    assert "no path: from the start the roadmap reaches" in proc.stdout
    assert json.loads(out.read_text())["status"] == "no_path"


@pytest.mark.parametrize(
    "args, message",
    [
        (["--set", "planner.walk_nodes=-1"], "planner.walk_nodes = -1"),
        (["--set", "planner.radious=3"], "unknown key 'radious' in planner (did you mean 'radius'?)"),
        (["--set", "start.position=[2, 2, 0.7]"], "start.position = [2.0, 2.0, 0.7] (walk): not on a walkable surface"),
        (["--set", "goal.position=[50, 2, 0]"], "goal.position = [50.0, 2.0, 0.0] (walk): outside the world bounds"),
        (["--set", "start.position=[5.5, 10, 0]"], "in collision: the walk body overlaps box 0 (wall)"),
        (["--modes", "swim"], "--modes 'swim': use walk, fly or walk,fly"),
    ],
)
def test_bad_input_is_one_line_exit_2_and_writes_nothing(args, message, tmp_path):
    out = tmp_path / "out.json"
    proc = run("plan", str(CONFIGS / "env_a.yaml"), *args, "--json", str(out))
    assert proc.returncode == 2
    assert message in proc.stderr
    assert proc.stderr.count("\n") == 1 and "Traceback" not in proc.stderr
    assert not out.exists()


def test_empty_and_non_yaml_files_exit_2(tmp_path):
    empty = tmp_path / "e.yaml"
    empty.write_text("")
    garbage = tmp_path / "g.yaml"
    garbage.write_text("{{{ not yaml")
    for path in (empty, garbage, tmp_path / "missing.yaml"):
        proc = run("plan", str(path))
        assert proc.returncode == 2 and proc.stderr.startswith("mmplan: error: ") and "Traceback" not in proc.stderr


@pytest.mark.slow
def test_view_writes_a_standalone_page(tmp_path):
    page = tmp_path / "a.html"
    proc = run("view", str(CONFIGS / "env_a.yaml"), "--html", str(page))
    assert proc.returncode == 0, proc.stderr
    html = page.read_text()
    assert len(html) > 100_000 and "<script" in html
    assert "http://" not in html.split("<script", 1)[0]  # nothing fetched from the network before the inlined viewer
    assert "<title>mmplan: env_a, " in html and 'id="mmplan-legend"' in html and "walkable platform" in html


def test_figures_write_the_papers_plots(tmp_path):
    small = tmp_path / "small.yaml"
    small.write_text(
        "world:\n  bounds: {min: [0, 0, 0], max: [6, 6, 3]}\n  boxes:\n"
        "    - {center: [3, 3, 0.75], size: [1, 6, 1.5]}\n"
        "start: {position: [1, 1, 0], mode: walk}\ngoal: {position: [5, 5, 0], mode: walk}\n"
        "planner: {walk_nodes: 80, fly_nodes: 80, radius: 3.0}\n"
    )
    proc = run("figures", str(small), "--out", str(tmp_path / "figs"))
    assert proc.returncode == 0, proc.stderr
    for name in ("fig4_roadmap.png", "fig5_nodes.png", "fig6_paths.png"):
        png = tmp_path / "figs" / name
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000
    assert "skipped Fig. 7" in proc.stdout and "--trajectory" in proc.stdout
    assert not (tmp_path / "figs" / "fig7_tracking.png").exists()
