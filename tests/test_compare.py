"""`mmplan compare`: the three baselines, and with --simulate the planned and the simulated saving."""

import json
import re
import subprocess
import sys

import pytest
import yaml

from tests.conftest import MINIMAL


def run(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "mmplan.cli", *args], capture_output=True, text=True, cwd=cwd, timeout=600)


@pytest.mark.slow
def test_compare_simulate_prints_planned_and_simulated_saving_side_by_side(tmp_path):
    exp = tmp_path / "minimal.yaml"
    exp.write_text(yaml.safe_dump({**MINIMAL, "planner": {**MINIMAL["planner"], "improve": 0}}))
    out, js = tmp_path / "sims", tmp_path / "compare.json"
    proc = run("compare", str(exp), "--simulate", "--out", str(out), "--json", str(js))
    assert proc.returncode == 0, proc.stderr
    assert "simulated [J]" in proc.stdout and "sim/plan" in proc.stdout
    saving = re.search(r"multi-modal saves (-?[\d.]+)% planned, (-?[\d.]+)% simulated of the flight-only energy", proc.stdout)
    assert saving, proc.stdout
    d = json.loads(js.read_text())
    mm, fly = d["multi-modal"]["simulation"], d["flight only"]["simulation"]
    assert mm["reached"] and fly["reached"]  # the flight-only plan lands on the goal and stands there
    assert "simulation" not in d["walking only"]
    for label, folder in (("multi-modal", "multi_modal"), ("flight only", "flight_only")):
        summary = json.loads((out / folder / "summary.json").read_text())
        assert summary["energy_J"] == d[label]["simulation"]["energy_J"]
        assert summary["planned_energy_J"] == d[label]["energy_J"]
    planned = 100 * (1 - d["multi-modal"]["energy_J"] / d["flight only"]["energy_J"])
    simulated = 100 * (1 - mm["energy_J"] / fly["energy_J"])
    assert float(saving.group(1)) == round(planned, 1) and float(saving.group(2)) == round(simulated, 1)
    # the plan is a prediction the simulation confirms: the two savings agree to a few points
    assert abs(planned - simulated) < 5.0 and simulated > 0


def test_compare_out_without_simulate_is_refused(tmp_path):
    exp = tmp_path / "minimal.yaml"
    exp.write_text(yaml.safe_dump(MINIMAL))
    proc = run("compare", str(exp), "--out", str(tmp_path / "o"))
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1 and "--out: only with --simulate" in proc.stderr
    assert not (tmp_path / "o").exists()
