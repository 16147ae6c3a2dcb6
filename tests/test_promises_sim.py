"""README promises of the simulating commands: `run`'s offline page, `figures --trajectory`,
`simulate --no-rg`, and exit code 1 when the simulated robot does not reach the goal.

Small worlds and short simulations; the one full `run` (a walk, a hop over a
low wall, a walk: about half a minute of simulated time) is marked slow.
"""

import base64
import json
import re
import subprocess
import sys

import numpy as np
import pytest
import yaml

from tests.test_promises_cli import HOP

# a 1.2 m straight walk on open ground: a few seconds of simulated time
STROLL = {
    "world": {"bounds": {"min": [0, 0, 0], "max": [4, 3, 2]}},
    "start": {"position": [1.2, 1.5, 0.0], "mode": "walk"},
    "goal": {"position": [2.4, 1.5, 0.0], "mode": "walk"},
    "planner": {"walk_nodes": 30, "fly_nodes": 30, "radius": 2.0, "seed": 0, "modes": ["walk"]},
}


def mmplan_cli(*args, timeout=600):
    return subprocess.run([sys.executable, "-m", "mmplan.cli", *map(str, args)], capture_output=True, text=True, timeout=timeout)


def _write(tmp_path_factory, name, experiment) -> str:
    path = tmp_path_factory.mktemp(name) / f"{name}.yaml"
    path.write_text(yaml.safe_dump(experiment))
    return path


@pytest.fixture(scope="module")
def stroll_yaml(tmp_path_factory):
    return _write(tmp_path_factory, "stroll", STROLL)


@pytest.mark.slow
def test_simulate_no_rg_tracks_without_the_reference_governor(stroll_yaml, tmp_path):
    on, off = tmp_path / "on", tmp_path / "off"
    proc_on = mmplan_cli("simulate", stroll_yaml, "--out", on)
    proc_off = mmplan_cli("simulate", stroll_yaml, "--no-rg", "--out", off)
    assert proc_on.returncode == 0, proc_on.stdout + proc_on.stderr
    assert proc_off.returncode == 0, proc_off.stdout + proc_off.stderr
    assert "RG on" in proc_on.stdout and "RG off" in proc_off.stdout
    s_on, s_off = (json.loads((d / "summary.json").read_text()) for d in (on, off))
    assert s_on["rg_enabled"] is True and s_off["rg_enabled"] is False
    assert s_off["friction"]["rg_active_fraction"] == 0.0  # never governed
    assert s_off["reached"] and s_off["goal_error_m"] <= s_off["tolerances"]["goal_m"]
    # the same plan tracked both times, and the runs differ only by the governor
    assert json.loads((on / "plan.json").read_text())["waypoints"] == json.loads((off / "plan.json").read_text())["waypoints"]


def test_simulate_exits_1_when_the_robot_does_not_reach_the_goal(stroll_yaml, tmp_path):
    out = tmp_path / "out"
    proc = mmplan_cli("simulate", stroll_yaml, "--set", "simulation.max_time_s=1.0", "--out", out)
    assert proc.returncode == 1, proc.stdout + proc.stderr
    assert "did NOT reach the goal" in proc.stdout and "Traceback" not in proc.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["reached"] is False and summary["goal_error_m"] > summary["tolerances"]["goal_m"]
    assert summary["sim_time_s"] <= 1.0 + 1e-6


@pytest.fixture(scope="module")
def hop_run(tmp_path_factory):
    pytest.importorskip("meshcat")
    path = _write(tmp_path_factory, "hop", HOP)
    out = path.parent / "out"
    proc = mmplan_cli("run", path, "--out", out)
    return path, out, proc


def _commands(html: str) -> list[dict]:
    import umsgpack

    blobs = re.findall(r'fetch\("data:application/octet-binary;base64,([A-Za-z0-9+/=]+)"\)', html)
    return [umsgpack.unpackb(base64.b64decode(b)) for b in blobs]


@pytest.mark.slow
def test_run_writes_an_offline_page_of_the_simulated_run(hop_run):
    _, out, proc = hop_run
    assert proc.returncode == 0, proc.stdout + proc.stderr
    for name in ("plan.json", "trajectory.npz", "summary.json", "trajectory_3d.png", "states.png", "friction.png", "energy.png", "view.html"):
        assert (out / name).stat().st_size > 0, name
    html = (out / "view.html").read_text()
    # offline: nothing is loaded from the network, the viewer's code is in the page
    assert not re.search(r"""(src|href)\s*=\s*["']?(https?:)?//""", html), "page loads a resource from the network"
    assert not re.search(r"""(fetch|import)\s*\(\s*["'`]https?:|url\(\s*["']?https?:""", html), "page fetches from the network"
    assert "MeshCat.Viewer" in html and len(html) > 500_000
    # complete: world, roadmap, path and the robot, animated along the simulated trajectory
    cmds = _commands(html)
    objects = {c["path"] for c in cmds if c["type"] == "set_object"}
    plan = json.loads((out / "plan.json").read_text())
    n_segments = sum(1 for a, b in zip(plan["waypoints"][:-1], plan["waypoints"][1:]) if a["mode"] != b["mode"]) + 1
    expected = ["world/obstacle_000", "roadmap/walk_nodes", "roadmap/fly_nodes", "robot/base/body"]
    expected += [f"path/segment_{k:03d}" for k in range(n_segments)]
    expected += [f"robot/legs/{leg}/prop" for leg in ("FL", "FR", "HL", "HR")]
    missing = [name for name in expected if f"/meshcat/mmplan/{name}" not in objects]
    assert not missing, missing
    (anim,) = [c for c in cmds if c["type"] == "set_animation"]
    clips = {a["path"]: a["clip"] for a in anim["animations"]}
    keys = [t for t in clips["/meshcat/mmplan/robot/base"]["tracks"] if t["name"] == ".position"][0]["keys"]
    x = np.load(out / "trajectory.npz")["x"]
    np.testing.assert_allclose(keys[0]["value"], x[0, :3], atol=0.02)
    np.testing.assert_allclose(keys[-1]["value"], x[-1, :3], atol=0.02)
    assert np.linalg.norm(np.array(keys[-1]["value"][:2]) - HOP["goal"]["position"][:2]) < 0.3  # it walked to the goal


@pytest.mark.slow
def test_figures_trajectory_draws_the_tracking_figures_of_a_run(hop_run, tmp_path):
    path, out, proc = hop_run
    assert proc.returncode == 0, proc.stdout + proc.stderr
    figs = tmp_path / "figs"
    fig = mmplan_cli("figures", path, "--trajectory", out / "trajectory.npz", "--out", figs)
    assert fig.returncode == 0, fig.stderr
    for name in ("fig4_roadmap.png", "fig5_nodes.png", "fig6_paths.png", "fig7_tracking.png", "fig7_transformation.png"):
        png = figs / name
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000, name
        assert f"wrote {png}" in fig.stdout
    without = mmplan_cli("figures", path, "--out", tmp_path / "plain")
    assert without.returncode == 0 and not list((tmp_path / "plain").glob("fig7_*"))
