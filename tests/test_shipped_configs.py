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
    assert off["gait_violations"] > 0 and off["walk_max_slip_mps"] > 3 * summary["tolerances"]["slip_mps"]
    assert summary["energy_budget"]["within_band"], summary["energy_explanation"]
    assert (out / "ablation.png").stat().st_size > 10_000
