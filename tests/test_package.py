"""The layering the design promises: sim/ never needs OMPL, the core never needs meshcat."""

import subprocess
import sys


def modules_after(code: str) -> set[str]:
    out = subprocess.run([sys.executable, "-c", code + "\nimport sys; print(' '.join(sys.modules))"], capture_output=True, text=True, check=True)
    return set(out.stdout.split())


def test_config_and_sim_load_without_ompl():
    loaded = modules_after("import mmplan, mmplan.config, mmplan.sim.rg")
    assert not any(m == "ompl" or m.startswith("ompl.") for m in loaded)


def test_planning_does_not_import_the_viewer():
    loaded = modules_after("import mmplan; mmplan.plan; import mmplan.cli")
    assert "ompl" in loaded
    assert "meshcat" not in loaded and "mmplan.viz" not in loaded


def test_lazy_exports_resolve():
    import mmplan

    assert mmplan.plan.__module__ == "mmplan.planner"
    assert mmplan.PlanResult.__name__ == "PlanResult"
