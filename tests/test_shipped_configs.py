"""Every shipped config is exercised: experiments plan (tests/test_cli.py runs them end to end),
sweep specs expand into fully validated experiments, the main job runs on a small world, and env A
is tracked with the reference-governor ablation."""

import json
import subprocess
import sys

import pytest

from mmplan.bench.sweep import expand_cells, load_spec
from tests.conftest import CONFIGS

SWEEPS = sorted((CONFIGS / "sweeps").glob("*.yaml"))


@pytest.mark.parametrize("spec_path", SWEEPS, ids=[p.name for p in SWEEPS])
def test_sweep_specs_expand_into_valid_experiments(spec_path):
    spec, base = load_spec(spec_path)
    cells = expand_cells(spec, base)
    assert cells and len({c.cell_id for c in cells}) == len(cells)
    for cell in cells:
        assert cell.experiment["planner"]["seed"] == cell.params["planner.seed"]


@pytest.mark.slow
def test_main_job_plans_simulates_and_writes_the_page(tmp_path):
    small = tmp_path / "hop.yaml"
    small.write_text(
        "# a low wall across a small field: walk, hop over, walk\n"
        "world:\n  bounds: {min: [0, 0, 0], max: [8, 6, 3]}\n  boxes:\n"
        "    - {name: wall, center: [4, 3, 0.3], size: [0.4, 6, 0.6]}\n"
        "start: {position: [1.5, 3, 0], mode: walk}\ngoal: {position: [6.5, 3, 0], mode: walk}\n"
        "planner: {walk_nodes: 150, fly_nodes: 150, radius: 3.0}\n"
    )
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, "-m", "mmplan.cli", "run", str(small), "--out", str(out)], capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    assert "reached the goal" in proc.stdout and "Traceback" not in proc.stderr
    for name in ("plan.json", "trajectory.npz", "summary.json", "view.html", "friction.png", "energy.png"):
        assert (out / name).stat().st_size > 0, name
    summary = json.loads((out / "summary.json").read_text())
    plan = json.loads((out / "plan.json").read_text())
    assert summary["reached"] and summary["goal_error_m"] <= 0.3
    assert summary["collision"]["collision_steps"] == 0
    assert summary["transitions_simulated"] == plan["energy_breakdown"]["transitions"] >= 2


@pytest.mark.slow
def test_env_a_tracking_meets_the_acceptance_checks_with_the_rg_ablation(tmp_path):
    """Issue 4 on the shipped env A, end to end (about 30 s): goal, modes, no collision, the RG
    keeps every stance foot in its pyramid, the same run without it slips, energy in the band."""
    out = tmp_path / "env_a"
    proc = subprocess.run(
        # the default plan (with improvement rounds): its turn at t = 51 s, where the RG used to let two
        # feet slip at 0.03 m/s for one control step, is held since the RG's restore is bounded (issue 14)
        [sys.executable, "-m", "mmplan.cli", "simulate", str(CONFIGS / "env_a.yaml"), "--ablation", "--out", str(out)],
        capture_output=True, text=True, timeout=1800,
    )
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    summary = json.loads((out / "summary.json").read_text())
    plan = json.loads((out / "plan.json").read_text())
    ablation = json.loads((out / "ablation.json").read_text())
    assert summary["reached"] and summary["goal_error_m"] <= 0.3
    assert summary["transitions_simulated"] == plan["energy_breakdown"]["transitions"] == 4
    assert summary["collision"]["collision_steps"] == 0
    on, off = ablation["rg_on"], ablation["rg_off"]
    assert on["gait_violations"] == 0 and on["walk_violations"] == 0 and on["walk_slip_samples"] == 0
    # RG off: the feet leave the pyramid and slide (the bristle feet at about 0.06 m/s, the regularised ones at 0.09)
    assert off["gait_violations"] > 0 and off["walk_slip_samples"] > 0 and off["walk_max_slip_mps"] > 2 * summary["tolerances"]["slip_mps"]
    assert summary["energy_budget"]["within_band"], summary["energy_explanation"]
    assert (out / "ablation.png").stat().st_size > 10_000


def test_env_d_friction_changes_the_cheapest_plan(tmp_path):
    """env_d: without its patches the plan walks straight across; with them it walks around the ice
    (no walk edge within the walking body's turn radius of it) and over the wet floor, at its own trot."""
    import numpy as np

    from mmplan.config import load_experiment
    from mmplan.costs.surfaces import unwalkable_near, walk_pieces
    from mmplan.modes import Mode
    from mmplan.world import walk_regions

    def plan_json(*extra):
        out = tmp_path / f"plan{len(extra)}.json"
        proc = subprocess.run(
            [sys.executable, "-m", "mmplan.cli", "plan", str(CONFIGS / "env_d.yaml"), "--json", str(out), *extra],
            capture_output=True, text=True, timeout=600,
        )
        assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
        return json.loads(out.read_text()), proc.stdout

    with_patches, stdout = plan_json()
    without, _ = plan_json("--set", "world.patches=[]")
    assert "time to goal:" in stdout
    assert without["energy_J"] < with_patches["energy_J"]
    exp = load_experiment(CONFIGS / "env_d.yaml")
    regions = walk_regions(exp)
    wet = next(k for k, reg in enumerate(regions) if "wet" in reg.name)
    on_wet = 0.0
    wps = with_patches["waypoints"]
    for a, b in zip(wps[:-1], wps[1:]):
        assert a["mode"] == b["mode"] == Mode.WALK.value  # it walks: flying over the ice costs far more
        assert unwalkable_near(regions, np.array(a["position"]), np.array(b["position"]), 0.0) is None
        on_wet += sum(d for k, d in walk_pieces(regions, a["position"], b["position"]) if k == wet)
    assert on_wet > 1.5  # across the wet floor (2 m wide)
    # time to goal (JSON): each walked piece at its surface's trot (simulation.walk.friction_gait: on
    # the wet floor, mu_c 0.2, the bristle feet trot and stop at the full speed)
    speed = exp.costs.walk_speed_mps
    t_dry, t_wet = without["time_to_goal_s"], with_patches["time_to_goal_s"]
    assert t_dry["walk"] == pytest.approx(without["distance_m"]["walk"] / speed, rel=1e-9)
    wet_speed = speed / regions[wet].speed_factor
    assert wet_speed == pytest.approx(min(speed, exp.simulation.walk.gait_at(regions[wet].kinetic).speed_mps))
    expected_s = (with_patches["distance_m"]["walk"] - on_wet) / speed + on_wet / wet_speed
    assert t_wet["walk"] == pytest.approx(expected_s, rel=1e-9)
    for t in (t_dry, t_wet):
        assert t["fly"] == t["transformations"] == 0.0 and t["total"] == pytest.approx(t["walk"], rel=1e-12)


@pytest.mark.slow
def test_env_d_tracking_holds_the_pyramid_on_the_wet_floor_only_with_the_rg(tmp_path):
    """Issue 14 on env_d: RG on, 0 pyramid violations at 1 mN (each foot on its own surface's mu_c)
    and no stance foot over 0.02 m/s; RG off, violations and slip where it turns onto and off the wet floor."""
    out = tmp_path / "env_d"
    proc = subprocess.run(
        [sys.executable, "-m", "mmplan.cli", "simulate", str(CONFIGS / "env_d.yaml"), "--ablation", "--out", str(out)],
        capture_output=True, text=True, timeout=1800,
    )
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    summary = json.loads((out / "summary.json").read_text())
    ablation = json.loads((out / "ablation.json").read_text())
    assert summary["reached"] and summary["collision"]["collision_steps"] == 0
    assert summary["friction"]["mu_by_surface"] == {"ground": 0.54, "patches.0 (ice)": 0.1, "patches.1 (wet floor)": 0.2}
    on, off = ablation["rg_on"], ablation["rg_off"]
    # the RG's constraint: every gait-stance foot inside its surface's pyramid at 1 mN, none slipping
    assert on["gait_violations"] == 0 and on["walk_max_slip_mps"] <= summary["tolerances"]["slip_mps"]
    # nor any foot touching while walking, one the gait has released included (lift-off; not the RG's: with
    # the regularised feet two such samples reached -1.35 mN, docs/simulation.md)
    assert summary["friction"]["walk_min_margin_N"] > -summary["tolerances"]["cone_N"]
    # RG off: the feet leave the pyramid and slide (on the bristle feet at 0.06 m/s where it turns onto and
    # off the wet floor; the regularised feet slid at 0.09)
    assert off["gait_violations"] > 0 and off["walk_slip_samples"] > 0 and off["walk_max_slip_mps"] > 2 * summary["tolerances"]["slip_mps"]
